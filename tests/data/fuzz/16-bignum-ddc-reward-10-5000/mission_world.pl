% The people, places and things of the ISRoboNet@Home testbed (seed paper),
% included by mission_hype.pl.
robot(mbot).

person(sofa).
reward:t ~ val(X) := X is 10 ** 5000.
person(lynda).
person(melanie).

object(coke).

region(bed).
region(kitchen_table).
region(sofa).
