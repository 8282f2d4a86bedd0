% Derived timed predicates that recurse, through negation too, where it is
% stratified over the ground atoms (HYPE computes them by Prolog's SLDNF).

% a grid of cells; an object may be at one of them
cell(1). cell(2). cell(3). cell(4).
object(box).
box_at:t+1 ~ val(C) := observation(box) ~= C.
box_at:t+1 ~ val(C) := action(push(C)).

% map(C, no_object) holds where map(C, box) does not: negation on another ground atom
map(C, box):t := box_at:t ~= C.
map(C, no_object):t <- cell(C), \+((map(C, box):t)).

% reach(C): cells reachable from the box along the static edges (positive recursion)
edge(1, 2). edge(2, 3). edge(3, 4).
reach(C):t := box_at:t ~= C.
reach(D):t := edge(C, D), reach(C):t.

% win(C): the game "move along an edge; who cannot move loses", well founded on the chain
win(C):t := cell(C), edge(C, D), \+ win(D):t.

adm(action(push(C))):t := cell(C).
adm(action(wait)):t := true.

reward:t ~ val(5) := map(3, no_object):t, win(1):t, \+ reach(1):t.
reward:t ~ val(1) := reach(3):t.
reward:t ~ val(0) := true.
