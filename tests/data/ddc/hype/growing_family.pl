visited(X):t+1 ~ val(true) := observation(start) ~= X.
visited(Y):t+1 ~ val(true) := visited(X):t ~= true, action(step), Y is X + 1.
adm(action(step)):t := true.
reward:t ~ val(1) := visited(3):t ~= true.
reward:t ~ val(0) := true.
