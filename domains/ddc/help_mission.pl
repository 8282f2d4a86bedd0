% The seed paper's mission with the full cost model, on the help library.
%
% Robert, at the bed, wants the coke from the kitchen table. The robot goes
% there, grasps the coke (0.7, the paper's capability; grasping costs 25),
% comes back and delivers it. Instead of grasping it may ask a person to
% grab it (action replacement, the paper's ask_help) or to show it how
% (policy demonstration). A request costs what the paper's factors add up
% to: who is asked (Robert asked the robot to do it: 20; Lynda 6; Melanie
% is robot-averse and never helps), a growing cost for each request the
% person already had (12 each), and the help type's complexity
% (demonstration highest). Lynda's latent mood makes her refuse now and
% then. Scenarios: scenarios/help_mission_*.txt.

robot(mbot).
person(robert).
person(lynda).
person(melanie).

task(0, goto(kitchen_table)).
task(1, grasp(coke)).
task(2, goto(bed)).
task(3, deliver(coke, robert)).
task_cost(goto(kitchen_table), 7).
task_cost(grasp(coke), 25).
task_cost(goto(bed), 7).
task_cost(deliver(coke, robert), 6).
goal_reward(100).

capability(mbot, goto(kitchen_table), 0.85).
capability(mbot, goto(bed), 0.85).
capability(mbot, deliver(coke, robert), 0.9).
skill(grasp).
uses(grasp(coke), grasp).
capability(mbot, grasp(coke), novice, 0.7).
capability(mbot, grasp(coke), taught, 0.95).
replaceable(grasp(coke)).
capability(robert, grasp(coke), 0.9).
capability(lynda, grasp(coke), 0.95).
capability(melanie, grasp(coke), 0.95).

offers(replacement).
offers(demonstration).
cost(person(robert), 20).
cost(person(lynda), 6).
cost(person(melanie), 6).
cost(complexity(replacement), 2).
cost(complexity(demonstration), 10).
cost(per_request, 12).
max_requests(2).
mood_prior(lynda, [0.7:available, 0.3:busy]).
mood_prior(robert, [0.9:available, 0.1:busy]).
refusal(available, 0.05).
refusal(busy, 0.6).
never_helps(melanie).

:- include('help/help.pl').

% the start state (observations override it: scenarios/help_mission_*.txt)
stage:0 ~ val(0).
skill(grasp):0 ~ val(novice).
requests(P):0 ~ val(0) := person(P).
