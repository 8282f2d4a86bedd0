% planted defect: never-fires (buying happens only at the shop)
% (the errand domain of clean.pl otherwise)
place(home).
place(shop).

at:0 ~ val(home).
carrying:0 ~ val(false).

adm(action(go(P))):t := place(P), \+ at:t ~= P.
adm(action(buy)):t := at:t ~= shop, carrying:t ~= false.
adm(action(wait)):t := true.

at:t+1 ~ finite([0.9:P, 0.1:Q]) := action(go(P)), at:t ~= Q.
at:t+1 ~ val(home) := action(buy), at:t ~= home.  % <- planted
carrying:t+1 ~ finite([0.8:true, 0.2:false]) := action(buy).

stop:t := carrying:t ~= true, at:t ~= home.

reward:t ~ val(50) := stop:t.
reward:t ~ val(-2) := action(go(_)).
reward:t ~ val(-5) := action(buy).
reward:t ~ val(-1) := action(wait).
