count:t+1 ~ val(V) := observation(count) ~= V.
adm(action(up)):t := true.
adm(action(down)):t := true.
count:t+1 ~ val(M) := action(up), count:t ~= N, M is N + 1.
count:t+1 ~ val(M) := action(down), count:t ~= N, M is N - 1.
reward:t ~ val(N) := count:t ~= N.
