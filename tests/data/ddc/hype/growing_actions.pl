pos:t+1 ~ val(P) := observation(pos) ~= P.
adm(action(go(Y))):t := pos:t ~= X, Y is X + 1.
pos:t+1 ~ val(Y) := action(go(Y)).
reward:t ~ val(0) := true.
