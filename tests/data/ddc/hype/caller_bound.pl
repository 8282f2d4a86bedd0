% Heads bound by the caller, and if-then-else in a timed body.
object(o1). object(o2).
place(shelf). place(desk).

at(O):t+1 ~ val(P) := observation(at(O)) ~= P.
at(O):t+1 ~ val(desk) := action(take(O)).
nb1(O, P):t+1 := object(O), at(O):t+1 ~= P, P \= shelf.

% neb1(Obj) is no_object where Obj has no neighbour; only neb1(o1) is ever asked
neb1(Obj):t ~ val(no_object) := \+ nb1(Obj, _):t.

adm(action(take(O))):t := object(O), at(O):t ~= shelf.
adm(action(wait)):t := true.

% if-then-else on the state: a bonus on the desk, a cost on the shelf
reward:t ~ val(R) := ( at(o2):t ~= desk -> R = 3 ; R = -2 ), neb1(o1):t ~= no_object.
reward:t ~ val(0) := true.
