% no cycle grows here, but one jump reaches 3,000 values of pos
pos:t+1 ~ val(P) := observation(pos) ~= P.
pos:t+1 ~ val(X) := action(jump), between(1, 3000, X).
adm(action(jump)):t := true.
reward:t ~ val(1) := pos:t ~= 7.
reward:t ~ val(0) := true.
