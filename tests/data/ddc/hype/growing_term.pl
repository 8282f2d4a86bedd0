n:t+1 ~ val(s(X)) := action(inc), n:t ~= X.
n:t+1 ~ val(P) := observation(n) ~= P.
adm(action(inc)):t := true.
reward:t ~ val(1) := n:t ~= s(s(z)).
reward:t ~ val(0) := true.
