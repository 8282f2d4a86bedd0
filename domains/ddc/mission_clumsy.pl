% A clumsy world for the mission domain: grasping the coke succeeds with
% probability 0.4, not the 0.7 the planner's mission.pl believes. Everything
% else is mission.pl's.
%
% DDC is first-match: for each variable the first clause (in text order)
% whose body holds gives the distribution. This clause comes before the
% include, so it is tried before mission.pl's grasp rule and overrides it;
% the other rules of have(O) still apply when this one's body fails.
% domains/world_clumsy.toml makes it the world of `symbio run --world`.
% check: intended overlap: this world's grasp overrides mission.pl's (it comes first)
have(O):t+1 ~ finite([0.4:mbot, 0.6:none]) := action(grasp(O)), near(O):t ~= true.

:- include('mission.pl').
