% The people, places and things of the ISRoboNet@Home testbed (seed paper),
% included by mission_hype.pl.
robot(mbot).

person(robert).
person(lynda).
person(melanie).

object(coke).

region(R) :- between(1, 100000, R).
