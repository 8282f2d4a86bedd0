% the reward clause reads a value the start never reaches: every Q is 0
light:t+1 ~ val(L) := observation(light) ~= L.
light:t+1 ~ val(on) := action(switch), light:t ~= dim.
adm(action(switch)):t := true.
adm(action(wait)):t := true.
reward:t ~ val(10) := light:t ~= on.
reward:t ~ val(0) := true.
