"""A client of ``symbio serve``, small enough for a ROS node to wrap.

    python docs/client.py [ROBOT.toml]      (symbio on PATH; tests/test_serve.py runs it)
"""
import json
import os
import subprocess
import sys


class Planner:
    """``symbio serve ROBOT`` as a subprocess: one JSON line out, one back."""

    def __init__(self, robot, command=("symbio", "serve")):
        self.proc = subprocess.Popen([*command, robot], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def ask(self, request):
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        reply = json.loads(self.proc.stdout.readline())
        if "error" in reply:
            raise ValueError(reply["error"])
        return reply        # {"action", "q", "domain", "step", "time_s"[, "handover"]}

    def decide(self, observations):
        """The action for what the robot observed: {"camera_tracker(mbot)": "sofa", ...}."""
        return self.ask({"observations": observations})

    def close(self):
        self.proc.stdin.close()          # end of input ends the server
        return self.proc.wait(timeout=30)


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    planner = Planner(sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "domains", "robot.toml"))
    seen = {"camera_tracker(mbot)": "sofa", "camera_tracker(robert)": "bed", "camera_tracker(lynda)": "kitchen_table",
            "camera_tracker(melanie)": "sofa", "dialog": "idle", "recv": "(none, none)", "have_goal": "none",
            "near(robert)": "false", "near(lynda)": "false", "near(melanie)": "true"}
    print(planner.decide(seen)["action"])                   # nobody calls: wait
    print(planner.decide({**seen, "recv": "(robert, call)"})["action"])   # Robert calls: navigate(bed)
    sys.exit(planner.close())
