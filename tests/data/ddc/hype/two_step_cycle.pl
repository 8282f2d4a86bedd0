% the counter grows through two variables: one computes, the other copies back
a:t+1 ~ val(A) := observation(a) ~= A.
b:t+1 ~ val(B) := observation(b) ~= B.
a:t+1 ~ val(A1) := b:t ~= B, A1 is B + 1.
b:t+1 ~ val(A) := a:t ~= A.
adm(action(wait)):t := true.
reward:t ~ val(0) := true.
