% HYPE's deterministic next-step facts: h:t+1 := Body is true at t+1 when the
% body holds and absent (false) otherwise, so \+ h:t reads "not asserted".
light:t+1 ~ val(L) := observation(light) ~= L.
light:t+1 ~ val(on) := action(switch), light:t ~= off.
light:t+1 ~ val(off) := action(switch), light:t ~= on.

% asserted only by the step that switched (the <- arrow is the same)
switched:t+1 := action(switch).
waited:t+1 <- action(wait).

adm(action(switch)):t := \+ switched:t.
adm(action(wait)):t := true.

stop:t := light:t ~= on, waited:t.
reward:t ~ val(20) := stop:t.
reward:t ~ val(-1) := true.
