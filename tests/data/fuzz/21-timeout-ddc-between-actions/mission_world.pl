% The people, places and things of the ISRoboNet@Home testbed (seed paper),
% included by mission_hype.pl.
robot(mbot).

person(robert).
person(lynda).
person(melanie).

object(coke).

adm(action(go(N))):t := between(1, 1000000, N).
region(bed).
region(kitchen_table).
region(sofa).
