% A static knowledge base that exercises the engine's control constructs and
% builtins. tests/test_prolog_swi.py queries every predicate below with fresh
% variables, in symbio's engine and in SWI-Prolog, and compares the solutions
% and their order, so each must have finitely many solutions whatever its
% arguments. Where symbio differs on purpose ([] is an atom, strings sort
% after atoms, ...), the test pins the case as an expected failure instead.

% --- control: conjunction, disjunction, if-then-else, soft cut, negation, cut ---
t_disj(X) :- ( X = a ; X = b ; X = c ).
t_ite(X, Y) :- member(X, [1, 2, 3, 4]), ( X mod 2 =:= 0 -> Y = even ; Y = odd ).
t_ite_cond(X) :- ( member(X, [1, 2, 3]), X > 1 -> true ; X = 0 ).
t_if_then(X) :- member(X, [1, 2, 3]), ( X >= 2 -> true ).
t_soft(X, Y) :- member(X, [1, 2]), ( member(Y, [a, b]) *-> true ; Y = none ).
t_soft_else(Y) :- ( fail *-> Y = then ; Y = else ).
t_not(X) :- member(X, [1, 2, 3]), \+ X = 2.
t_not2(X) :- member(X, [1, 2, 3]), not(X == 3).
t_cut(X) :- member(X, [1, 2, 3]), X >= 2, !.
t_cut_then(X) :- member(X, [1, 2, 3]), ( X >= 2 -> ! ; true ).
t_cut_disj(X) :- ( X = 1 ; X = 2 ), !.
t_cut_local(X) :- member(X, [1, 2, 3]), \+ \+ (!, true).
t_cut_call(X) :- member(X, [1, 2, 3]), call((!, X > 1)).
t_cut_clauses(X) :- t_first(X).
t_first(1).
t_first(2) :- !.
t_first(3).
t_once(X) :- once(member(X, [c, b, a])).
t_ignore(X) :- ignore(member(X, [])), X = done.
t_call(X) :- G = member(X), call(G, [p, q]).
t_call3(X, Y) :- call(append, X, Y, [1, 2]).
t_forall(R) :- ( forall(member(X, [2, 4, 6]), X mod 2 =:= 0) -> R = all_even ; R = not_all ).
t_true :- true.
t_fail :- fail.
t_false :- false.

% --- unification and comparison ---
t_unify(X, Y) :- f(X, b) = f(a, Y).
t_not_unify(R) :- ( f(a) \= f(b) -> R = yes ; R = no ).
t_identical(R) :- findall(X-Y, (member(X, [1, 1.0, a, "a"]), member(Y, [1, a]), X == Y), R).
t_not_identical(R) :- findall(X, (member(X, [1, 1.0, a]), X \== 1), R).
t_order(R) :- findall(O, (member(X-Y, [1-a, a-1, f(a)-g, 1.0-1, 1-1.0, "s"-1, "s"-f(a), "s"-"t", f(b)-f(a, a),
                                       g(a)-f(b), Z-1, 2-1.5, b-a, f(X1)-f(X1)]), compare(O, X, Y)), R).
t_order_ops(R) :- findall(X, (member(X-Y, [a-b, 2-1, f(a)-a, 1.0-1]), X @< Y), R).
t_order_ops2(R) :- findall(X, (member(X-Y, [a-b, 2-1, f(a)-a, 1.0-1]), X @>= Y), R).
t_msort(L) :- msort([c, 1, b, f(a), 2.0, a, 1, Z, g(a, b), f(b)], L).
t_sort(L) :- sort([c, a, b, a, 3, 1, 2, 1], L).
t_sort_mixed(L) :- sort([f(b), 2, 1.0, f(a, b), 1, "b", "a", 2], L).
t_list_to_set(L) :- list_to_set([c, a, b, a, c], L).

% --- arithmetic ---
t_is(E, X) :- member(E, [1 + 2, 7 / 2, 6 / 3, 7 // 2, -7 // 2, 7 mod -2, -7 mod 2, -7 rem 2, 2 ** 3,
                         2 ^ 10, 2.0 ** 3, 2 ** -1, max(1, 2.0), max(3, 2), min(2, 1), abs(-3), abs(-2.5),
                         sign(-2.5), sign(3), sign(0), sqrt(16), exp(0), log(1), log(8.0), truncate(2.7),
                         truncate(-2.7), round(2.5), round(-2.5), ceiling(2.1), floor(-2.1), 5 / 2.0,
                         1 << 3, 17 >> 2, 5 /\ 3, 5 \/ 3, xor(5, 3), \ 5, integer(2.5), integer(-2.5),
                         float(3), float_integer_part(2.5), float_fractional_part(-2.5), pi, e,
                         sin(0), cos(0), atan2(1, 1), atan(1, 1), 10 - 3 * 2, - (3), -(-(3)), + 4,
                         123456789012345678901234567890 * 2, 0.1 + 0.2, 1.0e10, [0'a], 3 - 1.5]),
                X is E.
t_compare(R) :- findall(X-Y, (member(X, [1, 2, 1.0]), member(Y, [1, 2.0]), X =:= Y), R).
t_compare2(R) :- findall(X, (member(X, [1, 2, 3]), X =\= 2, X < 3, X =< 3, X > 0, X >= 1), R).
t_between(X) :- between(1, 5, X).
t_between_empty(X) :- between(3, 1, X).
t_between_check(R) :- ( between(1, 5, 3) -> R = in ; R = out ).
t_between_inf(X) :- between(1, inf, X), X > 3, !.
t_succ(X, Y) :- succ(X, 4), succ(3, Y).
t_plus(X, Y, Z) :- plus(1, 2, X), plus(1, Y, 5), plus(Z, 2, 5).
t_numlist(L) :- numlist(1, 5, L).

% --- lists ---
t_member(X) :- member(X, [c, a, b, a]).
t_member_pattern(X) :- member(f(X), [f(1), g(2), f(3)]).
t_memberchk(X) :- memberchk(X, [a, b]).
t_memberchk_pattern(X) :- memberchk(f(X), [g(0), f(1), f(2)]).
t_append(X, Y) :- append(X, Y, [1, 2, 3]).
t_append_fwd(L) :- append([1, 2], [3], L).
t_append_partial(L, T) :- append([1], T, L).
t_length(N) :- length([a, b, c], N).
t_length_make(L) :- length(L, 2).
t_nth0(I, E) :- nth0(I, [a, b, c], E).
t_nth1(I, E) :- nth1(I, [a, b, c], E).
t_nth_fixed(E, F) :- nth0(1, [a, b, c], E), nth1(1, [a, b, c], F).
t_last(X) :- last([1, 2, 3], X).
t_reverse(L) :- reverse([1, 2, 3], L).
t_select(X, R) :- select(X, [a, b, c], R).
t_sum(S, T) :- sum_list([1, 2, 3], S), sumlist([1.5, 2], T).
t_max_min(A, B) :- max_list([3, 1, 4, 1, 5], A), min_list([3, 1, 4, 1, 5], B).
t_include(L) :- include(even, [1, 2, 3, 4], L).
t_exclude(L) :- exclude(even, [1, 2, 3, 4], L).
t_include_call(L) :- include(bigger(2), [1, 2, 3, 4], L).
even(X) :- X mod 2 =:= 0.
bigger(N, X) :- X > N.

% --- all-solutions ---
t_findall(L) :- findall(X-Y, (member(X, [1, 2]), member(Y, [a, b])), L).
t_findall_empty(L) :- findall(X, member(X, []), L).
t_findall_free(L) :- findall(f(X, Y), member(X, [1, 2]), L).
t_aggregate(C, S, M, N) :- aggregate_all(count, member(_, [a, b, c]), C), aggregate_all(sum(X), member(X, [1, 2, 3]), S),
                           aggregate_all(max(X), member(X, [1, 3, 2]), M), aggregate_all(min(X), member(X, [2, 1, 3]), N).
t_aggregate_bag(B, S) :- aggregate_all(bag(X), member(X, [c, a, c]), B), aggregate_all(set(X), member(X, [c, a, c]), S).
t_aggregate_empty(R) :- ( aggregate_all(max(X), member(X, []), M) -> R = M ; R = none ).

% --- types ---
t_types(X, Ts) :- member(X, [a, 1, 1.5, "s", f(x), [a], _]),
                  findall(T, (member(T, [var, nonvar, atom, number, integer, float, atomic, compound, callable,
                                         is_list, ground]), call(T, X)), Ts).

% --- recursion ---
t_path(X, Y) :- edge(X, Y).
t_path(X, Y) :- edge(X, Z), t_path(Z, Y).
edge(a, b).
edge(b, c).
edge(c, d).
count_items([], N, N).
count_items([_|T], A, N) :- B is A + 1, count_items(T, B, N).
t_count(N) :- count_items([a, b, c, d], 0, N).
t_fib(N, F) :- member(N, [0, 1, 2, 10, 20]), fib(N, F).
fib(0, 0) :- !.
fib(1, 1) :- !.
fib(N, F) :- A is N - 1, B is N - 2, fib(A, FA), fib(B, FB), F is FA + FB.

% --- errors: both systems must raise ---
t_unbound_arith(X) :- X is _ + 1.
t_unknown(X) :- no_such_predicate(X).
t_not_callable :- call(1).
