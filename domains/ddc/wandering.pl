% The wandering (communication) domain of the seed paper, in symbio's short style.
%
% The robot waits for people to call it, goes to whoever called, starts a
% conversation and confirms the mission the person asks for (then the mission
% domain, mission.pl, takes over). Only what changes is written; every state
% variable keeps its value otherwise (symbio's generated frame axioms).
% wandering_hype.pl is the same domain with every frame rule written out.

:- include('mission_world.pl').   % the people, places and things

% a new call comes from each person with the same weight: 10% in all
call_weights([W:none | Calls]) :-
    findall(1:P, person(P), Calls),
    length(Calls, N),
    W is 9 * N.

% --- the root state ----------------------------------------------------------
located(X):t+1 ~ val(R) := observation(camera_tracker(X)) ~= R.
robot_state:t+1 ~ val(S) := observation(dialog) ~= S.
called:t+1 ~ val(P) := observation(recv) ~= (P, call).
called:t+1 ~ val(none) := observation(recv) ~= (none, none).
goal:t+1 ~ val(G) := observation(have_goal) ~= G.
near(X):t+1 ~ val(V) := observation(near(X)) ~= V.
% no mission yet at the real step
mission:t+1 ~ val(none) := \+ mission:t ~= _.

near(P):t ~ finite([0.7:true, 0.3:false]) :=
    person(P), located(P):t ~= R, located(mbot):t ~= R.
near(P):t ~ val(false) :=
    person(P), located(P):t ~= R, located(mbot):t ~= S, R \= S.

% --- actions -------------------------------------------------------------------
adm(action(navigate(R))):t := region(R).
adm(action(wait)):t := true.
adm(action(respond(P, ready_to_help))):t :=
    person(P), robot_state:t ~= idle, called:t ~= P, near(P):t ~= true.
adm(action(respond(P, confirm_mission, want(P,O)))):t :=
    person(P), robot_state:t ~= conversation(P), goal:t ~= want(P,O).

% --- dynamics --------------------------------------------------------------------
located(mbot):t+1 ~ finite([0.85:R, 0.15:S]) := action(navigate(R)), located(mbot):t ~= S.

robot_state:t+1 ~ finite([0.9:conversation(P), 0.1:idle]) := action(respond(P, ready_to_help)).
robot_state:t+1 ~ finite([0.7:conversation(P), 0.3:idle]) :=
    action(wait), robot_state:t ~= conversation(P).
robot_state:t+1 ~ val(idle) := action(navigate(_)).

% a call is answered by starting a conversation, persists w.p. 0.9 otherwise
called:t+1 ~ val(none) := action(respond(P, ready_to_help)), robot_state:t+1 ~= conversation(P).
called:t+1 ~ finite([0.9:P, 0.1:none]) := called:t ~= P, person(P).  % check: intended overlap: answering a call ends it; otherwise the call persists w.p. 0.9
called:t+1 ~ finite(Weights) := called:t ~= none, call_weights(Weights).

% in conversation the person states what they want
goal:t+1 ~ finite([0.9:want(P,O), 0.1:none]) :=
    robot_state:t+1 ~= conversation(P), goal:t ~= none, object(O).
goal:t+1 ~ val(none) := robot_state:t+1 ~= idle.

mission:t+1 ~ val(M) := action(respond(_, confirm_mission, M)).

% --- goal and rewards ---------------------------------------------------------------
stop:t := mission:t ~= want(_,_).

reward:t ~ val(100) := stop:t.
reward:t ~ val(-7) := action(respond(_,_)).
reward:t ~ val(-7) := action(respond(_,_,_)).
reward:t ~ val(-8) := action(navigate(_)).
reward:t ~ val(-5) := action(wait).

maxV(_, 100):t := true.
