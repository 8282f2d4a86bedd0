% Tidying the table, on the help library: grasping is weak until someone
% demonstrates it.
%
% The robot puts three things from the table into the dishwasher, one grasp
% each. Its grasp succeeds 0.3 of the time until a person demonstrates the
% grasp (policy demonstration): then 0.9 for the rest of the run. A
% demonstration is the costliest request, so it pays only when several
% grasps lie ahead; Lynda may also grasp one thing for the robot (action
% replacement). Scenarios: scenarios/help_tidy_*.txt.

robot(mbot).
person(lynda).

task(0, grasp(cup)).
task(1, grasp(plate)).
task(2, grasp(bowl)).
task_cost(grasp(cup), 5).
task_cost(grasp(plate), 5).
task_cost(grasp(bowl), 5).
goal_reward(100).

skill(grasp).
uses(grasp(cup), grasp).
uses(grasp(plate), grasp).
uses(grasp(bowl), grasp).
capability(mbot, T, novice, 0.3) :- uses(T, grasp).
capability(mbot, T, taught, 0.9) :- uses(T, grasp).
replaceable(grasp(cup)).
replaceable(grasp(plate)).
replaceable(grasp(bowl)).
capability(lynda, T, 0.95) :- uses(T, grasp).

offers(replacement).
offers(demonstration).
cost(person(lynda), 4).
cost(complexity(replacement), 6).
cost(complexity(demonstration), 8).
cost(per_request, 3).
max_requests(2).
mood_prior(lynda, [0.8:available, 0.2:busy]).
refusal(available, 0.05).
refusal(busy, 0.7).

:- include('help/help.pl').

% the start state (observations override it: scenarios/help_tidy_*.txt)
stage:0 ~ val(0).
skill(grasp):0 ~ val(novice).
requests(P):0 ~ val(0) := person(P).
