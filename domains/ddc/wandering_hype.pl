% The wandering (communication) domain of the seed paper in HYPE's own style:
% every frame rule written by hand. wandering.pl is the same domain relying on
% symbio's generated frame axioms.

:- use_module('../planning/planning.pl').
:- use_module(library(lists)).
:- set_options(default).
:- set_current2nextcopy(false).

:- include('mission_world.pl').

builtin(person(_)).
builtin(region(_)).
builtin(object(_)).
builtin(call_weights(_)).

call_weights([W:none | Calls]) :-
    findall(1:P, person(P), Calls),
    length(Calls, N),
    W is 9 * N.

% observations of the real step
located(X):t+1 ~ val(R) := observation(camera_tracker(X)) ~= R.
robot_state:t+1 ~ val(S) := observation(dialog) ~= S.
called:t+1 ~ val(P) := observation(recv) ~= (P, call).
called:t+1 ~ val(none) := observation(recv) ~= (none, none).
goal:t+1 ~ val(G) := observation(have_goal) ~= G.
near(X):t+1 ~ val(V) := observation(near(X)) ~= V.
mission:t+1 ~ val(none) := \+ mission:t ~= _.

observation(camera_tracker(X)):t+1 ~ finite([1:_]) := true.
observation(dialog):t+1 ~ finite([1:_]) := true.
observation(recv):t+1 ~ finite([1:_]) := true.
observation(have_goal):t+1 ~ finite([1:_]) := true.
observation(near(X)):t+1 ~ finite([1:_]) := true.

near(P):t ~ finite([0.7:true, 0.3:false]) :=
    person(P), located(P):t ~= R, located(mbot):t ~= R.
near(P):t ~ val(false) :=
    person(P), located(P):t ~= R, located(mbot):t ~= S, \+(R = S).

% actions
adm(action(navigate(R))):t := region(R).
adm(action(wait)):t := true.
adm(action(respond(P, ready_to_help))):t :=
    person(P), robot_state:t ~= idle, called:t ~= P, near(P):t ~= true.
adm(action(respond(P, confirm_mission, want(P,O)))):t :=
    person(P), robot_state:t ~= conversation(P), goal:t ~= want(P,O).

% located(mbot)
located(mbot):t+1 ~ finite([0.85:R, 0.15:S]) := action(navigate(R)), located(mbot):t ~= S.
located(mbot):t+1 ~ val(S) := action(wait), located(mbot):t ~= S.
located(mbot):t+1 ~ val(S) := action(respond(_,_)), located(mbot):t ~= S.
located(mbot):t+1 ~ val(S) := action(respond(_,_,_)), located(mbot):t ~= S.

% persons stay where they are
located(P):t+1 ~ val(R) := person(P), located(P):t ~= R.

% robot_state
robot_state:t+1 ~ finite([0.9:conversation(P), 0.1:idle]) := action(respond(P, ready_to_help)).
robot_state:t+1 ~ finite([0.7:conversation(P), 0.3:idle]) :=
    action(wait), robot_state:t ~= conversation(P).
robot_state:t+1 ~ val(idle) := action(navigate(_)).
robot_state:t+1 ~ val(S) := action(wait), robot_state:t ~= S.
robot_state:t+1 ~ val(S) := action(respond(_,_,_)), robot_state:t ~= S.

% called
called:t+1 ~ val(none) := action(respond(P, ready_to_help)), robot_state:t+1 ~= conversation(P).
called:t+1 ~ finite([0.9:P, 0.1:none]) := called:t ~= P, person(P).  % check: intended overlap: answering a call ends it; otherwise the call persists w.p. 0.9
called:t+1 ~ finite(Weights) := called:t ~= none, call_weights(Weights).

% goal
goal:t+1 ~ finite([0.9:want(P,O), 0.1:none]) :=
    robot_state:t+1 ~= conversation(P), goal:t ~= none, object(O).
goal:t+1 ~ val(none) := robot_state:t+1 ~= idle.
goal:t+1 ~ val(G) := robot_state:t+1 ~= conversation(_), goal:t ~= G.

% mission
mission:t+1 ~ val(M) := action(respond(_, confirm_mission, M)).
mission:t+1 ~ val(M) := action(respond(_, ready_to_help)), mission:t ~= M.
mission:t+1 ~ val(M) := action(navigate(_)), mission:t ~= M.
mission:t+1 ~ val(M) := action(wait), mission:t ~= M.

% goal and rewards
stop:t := mission:t ~= want(_,_).

reward:t ~ val(100) := stop:t.
reward:t ~ val(-7) := action(respond(_,_)).
reward:t ~ val(-7) := action(respond(_,_,_)).
reward:t ~ val(-8) := action(navigate(_)).
reward:t ~ val(-5) := action(wait).

maxV(D,100):t := true.
