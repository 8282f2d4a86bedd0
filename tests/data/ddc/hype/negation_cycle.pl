% a true cycle through negation: HYPE's Prolog would loop on it
light:t+1 ~ val(L) := observation(light) ~= L.
adm(action(wait)):t := true.

dark:t := light:t ~= off, \+ bright:t.
bright:t := \+ dark:t.

reward:t ~ val(1) := dark:t.
reward:t ~ val(0) := true.
