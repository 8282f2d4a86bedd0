% The coke mission with an uncertain coke location, on the help library.
%
% Robert wants the coke. The robot goes to it, grasps it and brings it to him;
% it may not know where the coke is (known(where(coke)) is unknown, its belief
% says the kitchen table 0.6, the sofa 0.4): then going to it is a search that
% seldom finds it (0.3 a step). A person asked where the coke is tells the
% robot (information gathering); asking Robert, who wants it, costs more.
% Scenarios: scenarios/help_coke_*.txt (expected.json has VI's answers).

robot(mbot).
person(lynda).
person(robert).

task(0, goto(coke)).
task(1, grasp(coke)).
task(2, deliver(coke, robert)).
task_cost(goto(coke), 7).
task_cost(grasp(coke), 5).
task_cost(deliver(coke, robert), 6).
goal_reward(100).

needs(goto(coke), where(coke)).
uncertain(where(coke), [0.6:kitchen_table, 0.4:sofa]).
capability(mbot, goto(coke), unknown, 0.3).          % searching
capability(mbot, goto(coke), kitchen_table, 0.9).
capability(mbot, goto(coke), sofa, 0.8).             % farther: more can go wrong
capability(mbot, grasp(coke), 0.8).
capability(mbot, deliver(coke, robert), 0.9).

offers(information).
cost(person(lynda), 3).
cost(person(robert), 10).                            % he asked the robot to do it
cost(complexity(information), 1).
cost(per_request, 2).
max_requests(2).
mood_prior(lynda, [0.9:available, 0.1:busy]).
mood_prior(robert, [0.9:available, 0.1:busy]).
refusal(available, 0.05).
refusal(busy, 0.8).

:- include('help/help.pl').

% the start state (observations override it: scenarios/help_coke_*.txt)
stage:0 ~ val(0).
known(where(coke)):0 ~ val(unknown).
requests(P):0 ~ val(0) := person(P).
