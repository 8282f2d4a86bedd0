pos:t+1 ~ val(X1) := action(right), pos:t ~= X, X1 is X+1.
pos:t+1 ~ val(X1) := action(left), pos:t ~= X, X1 is X-1.
pos:t+1 ~ val(P) := observation(pos) ~= P.
adm(action(left)):t := true.
adm(action(right)):t := true.
reward:t ~ val(10) := pos:t ~= 3.
reward:t ~ val(-1) := true.
