% The mission (pick-up) domain of the seed paper, in symbio's short style.
%
% The robot mbot must bring the coke to the person who asked for it (the
% observed goal want(Person, coke)). It can grasp and deliver the coke itself,
% or ask a person near it for help: the helper walks to the coke, picks it up
% and walks to the robot, which then receives it. Asking the requester costs
% more. Only what an action changes is written: every state variable keeps its
% value when no rule below matches (symbio generates those frame axioms;
% `symbio compile --explain` lists them). mission_hype.pl is the same domain
% with every frame rule written out, as HYPE needs it.

% --- the world -----------------------------------------------------------
:- include('mission_world.pl').   % the people, places and things

agent(X) :- robot(X) ; person(X).
% the robot can be near persons and objects
nearable(X) :- person(X) ; object(X).

% --- the root state: copied from the observations of the real step ---------
located(X):t+1 ~ val(R) := observation(camera_tracker(X)) ~= R.
have(O):t+1 ~ val(H) := observation(have(O)) ~= H.
asked:t+1 ~ val(A) := observation(recv) ~= A.
goal:t+1 ~ val(G) := observation(have_goal) ~= G.
near(X):t+1 ~ val(V) := observation(near(X)) ~= V.

% near is re-sampled every step: likely when in the same region as the robot
near(X):t ~ finite([0.7:true, 0.3:false]) :=
    nearable(X), located(X):t ~= R, located(mbot):t ~= R.
near(X):t ~ val(false) :=
    nearable(X), located(X):t ~= R, located(mbot):t ~= S, R \= S.

% --- actions -----------------------------------------------------------------
adm(action(navigate(R))):t := region(R).
adm(action(wait)):t := true.
adm(action(grasp(O))):t := object(O), have(O):t ~= none.
adm(action(deliver(O,P))):t := object(O), have(O):t ~= mbot, person(P), near(P):t ~= true.
adm(action(receive(O,P))):t := object(O), person(P), have(O):t ~= P, near(P):t ~= true.
adm(action(ask_help(O,P))):t :=
    object(O), have(O):t ~= none, asked:t ~= (none,none), person(P), near(P):t ~= true.

% --- the robot ---------------------------------------------------------------
located(mbot):t+1 ~ finite([0.85:R, 0.15:S]) := action(navigate(R)), located(mbot):t ~= S.

% --- the helper: asked now, or still helping ------------------------------------
helping(P):t := action(ask_help(_,P)).
helping(P):t := asked:t ~= (_,P), \+ action(receive(_,P)).

% --- who has the object ----------------------------------------------------------
have(O):t+1 ~ finite([0.9:P, 0.05:mbot, 0.05:none]) := action(deliver(O,P)).
have(O):t+1 ~ finite([0.9:mbot, 0.05:P, 0.05:none]) := action(receive(O,P)).
have(O):t+1 ~ finite([0.7:mbot, 0.3:none]) := action(grasp(O)), near(O):t ~= true.
% the helper picks the object up where it lies
have(O):t+1 ~ val(P) :=  % check: intended overlap: the robot's own grasp decides have(O) in the step it grasps; a pending helper picks the object up in a later step
    helping(P):t, have(O):t ~= none, located(P):t ~= R, located(O):t ~= R.

% --- the request for help ---------------------------------------------------------
asked:t+1 ~ val((O,P)) := action(ask_help(O,P)).
asked:t+1 ~ val((none,none)) := action(receive(O,_)), have(O):t+1 ~= mbot.

% --- the helper walks to the object, then (carrying it) to the robot ----------------
located(P):t+1 ~ val(R) :=
    person(P), helping(P):t, have(O):t ~= none, located(O):t ~= R.
located(P):t+1 ~ val(R) :=
    person(P), helping(P):t, have(O):t ~= P, located(mbot):t+1 ~= R.

% --- a carried object moves with whoever has it ---------------------------------------
located(O):t+1 ~ val(R) :=
    object(O), have(O):t+1 ~= H, agent(H), located(H):t+1 ~= R.

% --- goal and rewards (HYPE takes the first matching reward clause) -------------------
stop:t := goal:t ~= want(P,O), have(O):t ~= P, asked:t ~= (none,none).

reward:t ~ val(100) := stop:t.
reward:t ~ val(-20) := action(ask_help(_,P)), goal:t ~= want(P,_).
reward:t ~ val(-6) := action(ask_help(_,_)).
reward:t ~ val(-7) := action(navigate(_)).
reward:t ~ val(-5) := action(wait).
reward:t ~ val(-25) := action(grasp(_)).
reward:t ~ val(-6) := action(deliver(_,_)).
reward:t ~ val(-6) := action(receive(_,_)).

maxV(_, 100):t := true.
