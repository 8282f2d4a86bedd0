% The people, places and things of the ISRoboNet@Home testbed (seed paper),
% included by mission_hype.pl.
object(o(N)) :- object(N).
robot(mbot).

person(robert).
person(lynda).
person(melanie).

object(coke).

region(bed).
region(kitchen_table).
region(sofa).
