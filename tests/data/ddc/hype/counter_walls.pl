% a +-1 counter bounded by walls at 0 and 6: a finite model, grounded step by step
pos:t+1 ~ val(P) := observation(pos) ~= P.
pos:t+1 ~ val(X1) := action(right), pos:t ~= X, X < 6, X1 is X+1.
pos:t+1 ~ val(X1) := action(left), pos:t ~= X, X > 0, X1 is X-1.
adm(action(left)):t := true.
adm(action(right)):t := true.
stop:t := pos:t ~= 4.
reward:t ~ val(10) := stop:t.
reward:t ~ val(-1) := true.
