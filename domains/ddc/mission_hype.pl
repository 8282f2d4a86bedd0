% The mission (pick-up) domain of the seed paper, written in HYPE's own style:
% planner directives and helpers left in, facts in an included file, and every
% frame rule ("this stays the same") written by hand, for every action that does
% not change a variable. symbio reads it as it is; mission.pl is the same domain
% relying on symbio's generated frame axioms instead.

:- use_module('../planning/planning.pl').
:- use_module(library(lists)).

% Options
:- set_options(default),
   set_query_propagation(true),
   set_inference(backward(lazy)).
:- set_current2nextcopy(false).

:- include('mission_world.pl').

% static predicates callable from timed clauses
builtin(robot(_)).
builtin(person(_)).
builtin(object(_)).
builtin(region(_)).
builtin(agent(_)).
builtin(holder(_)).
builtin(nearable(_)).

agent(N) :- object(N); robot(N); person(N).
holder(H) :- robot(H) ; person(H).
nearable(X) :- person(X) ; object(X).

%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%
% observations of the real step
located(X):t+1 ~ val(R) := observation(camera_tracker(X)) ~= R.
have(O):t+1 ~ val(H) := observation(have(O)) ~= H.
asked:t+1 ~ val(A) := observation(recv) ~= A.
goal:t+1 ~ val(G) := observation(have_goal) ~= G.
near(X):t+1 ~ val(V) := observation(near(X)) ~= V.

% sensor models: any observed value is accepted
observation(camera_tracker(X)):t+1 ~ finite([1:_]) := true.
observation(have(O)):t+1 ~ finite([1:_]) := true.
observation(recv):t+1 ~ finite([1:_]) := true.
observation(have_goal):t+1 ~ finite([1:_]) := true.
observation(near(X)):t+1 ~ finite([1:_]) := true.

near(X):t ~ finite([0.7:true, 0.3:false]) :=
    nearable(X), located(X):t ~= R, located(mbot):t ~= R.
near(X):t ~ val(false) :=
    nearable(X), located(X):t ~= R, located(mbot):t ~= S, \+(R = S).

%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%
% actions
adm(action(navigate(R))):t := region(R).
adm(action(wait)):t := true.
adm(action(grasp(O))):t := object(O), have(O):t ~= none.
adm(action(deliver(O,P))):t := object(O), have(O):t ~= mbot, person(P), near(P):t ~= true.
adm(action(receive(O,P))):t := object(O), person(P), have(O):t ~= P, near(P):t ~= true.
adm(action(ask_help(O,P))):t :=
    object(O), have(O):t ~= none, asked:t ~= (none, none), person(P), near(P):t ~= true.

%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%
% located(mbot)
located(mbot):t+1 ~ finite([0.85:R, 0.15:S]) := action(navigate(R)), located(mbot):t ~= S.
located(mbot):t+1 ~ val(S) := action(wait), located(mbot):t ~= S.
located(mbot):t+1 ~ val(S) := action(grasp(_)), located(mbot):t ~= S.
located(mbot):t+1 ~ val(S) := action(deliver(_,_)), located(mbot):t ~= S.
located(mbot):t+1 ~ val(S) := action(receive(_,_)), located(mbot):t ~= S.
located(mbot):t+1 ~ val(S) := action(ask_help(_,_)), located(mbot):t ~= S.

% the helper
helping(P):t := action(ask_help(_,P)).
helping(P):t := asked:t ~= (_,P), \+ action(receive(_,P)).

% have(O)
have(O):t+1 ~ finite([0.9:P, 0.05:mbot, 0.05:none]) := action(deliver(O,P)).
have(O):t+1 ~ finite([0.9:mbot, 0.05:P, 0.05:none]) := action(receive(O,P)).
have(O):t+1 ~ finite([0.7:mbot, 0.3:none]) := action(grasp(O)), near(O):t ~= true.
have(O):t+1 ~ val(P) :=  % check: intended overlap: the robot's own grasp decides have(O) in the step it grasps; a pending helper picks the object up in a later step
    helping(P):t, have(O):t ~= none, located(P):t ~= R, located(O):t ~= R.
have(O):t+1 ~ val(H) := action(grasp(O)), \+ near(O):t ~= true, have(O):t ~= H.
have(O):t+1 ~ val(H) := object(O), action(navigate(_)), have(O):t ~= H.
have(O):t+1 ~ val(H) := object(O), action(wait), have(O):t ~= H.
have(O):t+1 ~ val(H) := object(O), action(ask_help(_,_)), have(O):t ~= H.

% asked
asked:t+1 ~ val((O,P)) := action(ask_help(O,P)).
asked:t+1 ~ val((none, none)) := action(receive(O,_)), have(O):t+1 ~= mbot.
asked:t+1 ~ val(A) := action(receive(_,_)), asked:t ~= A.
asked:t+1 ~ val(A) := action(navigate(_)), asked:t ~= A.
asked:t+1 ~ val(A) := action(wait), asked:t ~= A.
asked:t+1 ~ val(A) := action(grasp(_)), asked:t ~= A.
asked:t+1 ~ val(A) := action(deliver(_,_)), asked:t ~= A.

% located(P): the helper walks to the object, then to the robot
located(P):t+1 ~ val(R) :=
    person(P), helping(P):t, have(O):t ~= none, located(O):t ~= R.
located(P):t+1 ~ val(R) :=
    person(P), helping(P):t, have(O):t ~= P, located(mbot):t+1 ~= R.
located(P):t+1 ~ val(R) := person(P), action(navigate(_)), located(P):t ~= R.
located(P):t+1 ~ val(R) := person(P), action(wait), located(P):t ~= R.
located(P):t+1 ~ val(R) := person(P), action(grasp(_)), located(P):t ~= R.
located(P):t+1 ~ val(R) := person(P), action(deliver(_,_)), located(P):t ~= R.
located(P):t+1 ~ val(R) := person(P), action(receive(_,_)), located(P):t ~= R.
located(P):t+1 ~ val(R) := person(P), action(ask_help(_,_)), located(P):t ~= R.

% located(O): a carried object moves with whoever has it
located(O):t+1 ~ val(R) :=
    object(O), have(O):t+1 ~= H, \+(H = none), located(H):t+1 ~= R.
located(O):t+1 ~ val(R) := object(O), have(O):t+1 ~= none, located(O):t ~= R.

% goal
goal:t+1 ~ val(G) := goal:t ~= G.

%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%
% goal and rewards
stop:t := goal:t ~= want(P,O), have(O):t ~= P, asked:t ~= (none, none).

reward:t ~ val(100) := stop:t.
reward:t ~ val(-20) := action(ask_help(_,P)), goal:t ~= want(P,_).
reward:t ~ val(-6) := action(ask_help(_,_)).
reward:t ~ val(-7) := action(navigate(_)).
reward:t ~ val(-5) := action(wait).
reward:t ~ val(-25) := action(grasp(_)).
reward:t ~ val(-6) := action(deliver(_,_)).
reward:t ~ val(-6) := action(receive(_,_)).

maxV(D,100):t := true.
maxV(100).
maxV(_, 100).

%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%%
% planner settings and helpers (HYPE's; symbio does not need them)
par(mission, N, UsedD, End) :-
    End = 1,
    N = 300,       % episodes
    UsedD = 10,    % planner horizon
    getparam(mission).

getparam(mission) :-
    bb_put(user:spant, 0),
    setparam(
        % enable abstraction
        false,
        % ratio of the samples reserved for the first action
        1.0,
        % use correct formula (leave true)
        true,
        % strategy to store V function
        max,
        % ExecAction
        best,
        % most,
        % Domain
        propfalse,
        % relfalse,
        % Discount
        0.9,
        % probability to explore in the beginning (first sample)
        0.1,
        % probability to explore in the end (last sample)
        0.1,
        % number of previous samples to use to estimate Q. Larger is better but slower
        100,
        % max horizon span
        100,
        % lambda init
        0.9,
        % lambda final
        0.9,
        % UCBV
        false,
        % decay
        0.015,
        % action selection: softmax | egreedy
        egreedy,
        % softmax,
        % Pruning
        0,
        % WHeuInit
        -0.1,
        % WHeuFinal
        -0.1),
    !.

score(_, Avg, Avg).

plotepisode(E, N) :-
    open('dataE.txt', 'write', S),
    NN is N + 1,
    term_to_atom(p(NN, E), I),
    (   search_query(I, next(located(mbot)) ~= R),
        write(S, R), nl(S),
        fail
    ;   true
    ),
    close(S), !.

search_query(I, Q) :-
    distributionalclause:proof_query_backward(I, Q).
