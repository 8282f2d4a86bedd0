% clauses HYPE users write that do not mean what they look like
light:t+1 ~ val(L) := observation(light) ~= L.
action_performed:t+1 := action(switch).
light:t+1 ~ val(on) := action(switch).
\+(action_performed:0) <- true.
nothing(no_object):t ~= val(Yes) <- light:t ~= Yes.
adm(action(switch)):t := true.
adm(action(wait)):t := \+ action_performed:t.
reward:t+1 ~ val(R) <- light:t ~= on, R = 1.
reward:t ~ val(0) := true.
