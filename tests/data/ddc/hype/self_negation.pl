light:t+1 ~ val(L) := observation(light) ~= L.
adm(action(wait)):t := true.
odd:t := \+ odd:t.
reward:t ~ val(1) := odd:t.
