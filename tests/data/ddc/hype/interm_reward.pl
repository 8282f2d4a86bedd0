% a reward that reads an action-dependent per-step variable (HYPE: sampled when
% the body needs it; at a stop state, with no action, it is undefined)
place(start). place(goal).
at:t+1 ~ val(P) := observation(at) ~= P.
at:t+1 ~ val(goal) := moved:t ~= yes.

% per-step effect of moving: the robot slips half of the time
moved:t ~ finite([0.5:yes, 0.5:no]) := action(move).

adm(action(move)):t := true.
adm(action(wait)):t := true.

stop:t := at:t ~= goal.
reward:t ~ val(-3) := moved:t ~= no.
reward:t ~ val(10) := stop:t.
reward:t ~ val(-1) := \+ moved:t ~= yes.
reward:t ~ val(0) := true.
