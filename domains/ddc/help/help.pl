% The help library: the seed paper's three help types (section II-F) and the
% cost factors of a help request, for a domain to include:
%
%     :- include('help/help.pl').
%
% A mission is an ordered list of tasks; the robot does the current one
% itself (do(T), with its capability) or asks a person for help. Everything
% below is generic: a domain only declares its world (the facts listed next),
% its start state (the priors) and, if it wants, rules of its own.
%
% --- what the author declares -------------------------------------------------
%   robot(R).                         the robot (one)
%   person(P).                        who can be asked
%   task(I, T).                       the mission's tasks, I = 0, 1, 2, ... in order
%   task_cost(T, C).                  what doing T costs the robot (reward -C)
%   goal_reward(G).                   paid once, when every task is done (stop)
%   capability(R, T, C).              the robot does T with success probability C
%   capability(R, T, Level, C).       ... for a task T that uses(T, K) a skill K:
%                                     Level is skill(K)'s value, novice or taught
%                                     ... for a task T that needs(T, Q) a fact Q
%                                     the robot may not know: Level is known(Q)'s
%                                     value, unknown or the value (its belief)
%   capability(P, T, C).              person P does T (action replacement)
%   uses(T, K).  skill(K).            T is done with skill K (demonstration raises it)
%   needs(T, Q).  uncertain(Q, D).    T depends on Q, whose value the robot holds a
%                                     belief D about (a finite list P:V); a person
%                                     asked resolves it (information gathering)
%   replaceable(T).                   a person may do T in the robot's place
%   offers(Type).                     the help types the robot may ask for:
%                                     replacement, information, demonstration
%   The cost factors of a request (all optional, each a term; they add up):
%   cost(person(P), C).               asking P costs C (a robot-averse person: more)
%   cost(complexity(Type), C).        per help type (demonstration highest)
%   cost(per_request, G).             G more for each request P already had
%   max_requests(M).                  the request counter stops at M
%   mood_prior(P, D).                 P's latent mood, drawn when P is asked
%                                     (D a finite list P:Mood) ...
%   refusal(Mood, R).                 ... and the probability P refuses in that mood
%   never_helps(P).                   P always refuses
%
% --- the state it adds (observe them by these names) ------------------------------
%   stage          the index of the current task (every task done: stop)
%   skill(K)       novice or taught
%   known(Q)       unknown, or Q's value
%   requests(P)    how many times P was asked (at most max_requests)
% Per step (after the action): mood(P), answer(P) (agree, refuse), outcome(T)
% (success, failure).
%
% Rewards come first-match: the goal, then the request's cost, then the
% task's cost; a domain's own reward clauses come after these.
%
% The start state: the domain writes a prior for stage, skill(K), known(Q) and
% requests(P) (e.g. `stage:0 ~ val(0).`); a scenario's observations override it.
% known(Q) is the robot's belief state: the robot's own tries neither reveal nor
% rule out a value (their success does not depend on it), so until someone
% answers, its belief stays D, and the answer is drawn from D.
%
% RDDL has no includes: `python -m symbio.authoring.help_rddl DOMAIN.pl
% [SCENARIO ...] --out DIR` writes the same model in RDDL from a domain's
% declarations (equal under VI: tests/test_help_types.py).

% optional declarations: no clause means none
offers(_) :- fail.
never_helps(_) :- fail.
uncertain(_, _) :- fail.
uses(_, _) :- fail.
needs(_, _) :- fail.
skill(_) :- fail.
replaceable(_) :- fail.
mood_prior(_, _) :- fail.
cost(_, _) :- fail.
capability(_, _, _) :- fail.
capability(_, _, _, _) :- fail.
task_cost(_, _) :- fail.
refusal(_, _) :- fail.
max_requests(_) :- fail.

% --- the real step: the state as observed ---------------------------------------------
stage:t+1 ~ val(S) := observation(stage) ~= S.
skill(K):t+1 ~ val(L) := skill(K), observation(skill(K)) ~= L.
known(Q):t+1 ~ val(V) := uncertain(Q, _), observation(known(Q)) ~= V.
requests(P):t+1 ~ val(N) := person(P), observation(requests(P)) ~= N.

% --- the mission ------------------------------------------------------------------------
tasks(N) :- findall(T, task(_, T), Ts), length(Ts, N).
current(T):t := stage:t ~= S, task(S, T).
stop:t := stage:t ~= S, tasks(S).

% --- the actions: the robot's own, and the three help types ---------------------------
adm(action(do(T))):t := current(T):t.
% action replacement: a person does the current task
adm(action(ask_replace(P, T))):t :=
    offers(replacement), current(T):t, replaceable(T), person(P).
% information gathering: a person tells the robot what it does not know
adm(action(ask_info(P, Q))):t :=
    offers(information), uncertain(Q, _), known(Q):t ~= unknown, person(P).
% policy demonstration: a person shows the robot the skill the current task needs
adm(action(ask_demo(P, K))):t :=
    offers(demonstration), current(T):t, uses(T, K), skill(K):t ~= novice, person(P).

help_type(ask_replace(P, _), P, replacement).
help_type(ask_info(P, _), P, information).
help_type(ask_demo(P, _), P, demonstration).
asking(P, Type):t := action(A), help_type(A, P, Type).

% --- will the person help? A latent mood, drawn at each request -----------------------
mood(P):t ~ finite(D) := asking(P, _):t, mood_prior(P, D).  % check: intended gap: a mood is drawn only in a step that asks the person; nothing reads it otherwise
% check: intended unread-variable: a person who never helps always answers refuse, which no rule needs to read
answer(P):t ~ val(refuse) := asking(P, _):t, never_helps(P).  % check: intended gap: an answer exists only in a step that asks the person; nothing reads it otherwise
answer(P):t ~ finite([R:refuse, A:agree]) :=  % check: intended gap: an answer exists only in a step that asks the person; nothing reads it otherwise
    asking(P, _):t, mood_prior(P, _), mood(P):t ~= M, refusal(M, R), A is 1 - R.
answer(P):t ~ val(agree) := asking(P, _):t, \+ mood_prior(P, _), \+ never_helps(P).  % check: intended gap: an answer exists only in a step that asks the person

% --- how the current task turns out ----------------------------------------------------
outcome(T):t ~ finite([C:success, F:failure]) :=  % check: intended gap: a task's outcome exists only in the step that attempts it; nothing reads it otherwise
    action(do(T)), uses(T, K), skill(K):t ~= L, robot(R), capability(R, T, L, C), F is 1 - C.
outcome(T):t ~ finite([C:success, F:failure]) :=  % check: intended gap: a task's outcome exists only in the step that attempts it; nothing reads it otherwise
    action(do(T)), needs(T, Q), known(Q):t ~= V, robot(R), capability(R, T, V, C), F is 1 - C.
outcome(T):t ~ finite([C:success, F:failure]) :=  % check: intended gap: a task's outcome exists only in the step that attempts it; nothing reads it otherwise
    action(do(T)), robot(R), capability(R, T, C), F is 1 - C.
outcome(T):t ~ finite([C:success, F:failure]) :=  % check: intended gap: a task's outcome exists only in the step that attempts it; nothing reads it otherwise
    action(ask_replace(P, T)), answer(P):t ~= agree, capability(P, T, C), F is 1 - C.

% --- the effects ---------------------------------------------------------------------------
stage:t+1 ~ val(S1) := stage:t ~= S, task(S, T), outcome(T):t ~= success, S1 is S + 1.
skill(K):t+1 ~ val(taught) := action(ask_demo(P, K)), answer(P):t ~= agree.
% the answer is drawn from the robot's belief: what it learns is what it believed likely
known(Q):t+1 ~ finite(D) := action(ask_info(P, Q)), answer(P):t ~= agree, uncertain(Q, D).
requests(P):t+1 ~ val(N1) :=
    asking(P, _):t, requests(P):t ~= N, max_requests(M), N1 is min(N + 1, M).

% --- the cost factors of a request: each a term, summed ----------------------------------
cost_factor(P, _, _, C) :- cost(person(P), C).
cost_factor(_, Type, _, C) :- cost(complexity(Type), C).
cost_factor(_, _, N, C) :- cost(per_request, G), C is G * N.
request_cost(P, Type, N, C) :- findall(X, cost_factor(P, Type, N, X), Xs), sum_list(Xs, C).

% --- rewards (first match) ------------------------------------------------------------------
reward:t ~ val(G) := stop:t, goal_reward(G).
reward:t ~ val(R) :=
    asking(P, Type):t, requests(P):t ~= N, request_cost(P, Type, N, C), R is -C.
reward:t ~ val(R) := action(do(T)), task_cost(T, C), R is -C.
