"""Every tolerance the tests use, in one place (the README's tolerance table mirrors this file)."""

#: grid_violation / continuous checks at the constraint points (docs/design.md, Metrics): normalised by τmax.
GRID_VIOLATION = 1e-6
#: toppra-lp vs toppra (seidel) duration, relative.
ORACLE_DURATION_REL = 1e-6
#: socp ≤ toppra-lp holds up to this relative slack (solver precision).
SOCP_LE_RA_REL = 1e-7
#: at N = 1000 the SOCP and TOPP-RA durations are within this relative distance.
SOCP_RA_CLOSE_REL = 1e-3
#: seed scenario: toppra-lp duration within ±3 % of the seed's 1.4788 s.
SEED_DURATION_REL = 0.03
#: RNEA at the constraint points vs the linear model (m a + c b + g), normalised by τmax.
RNEA_MODEL = 1e-8
#: finite-difference checks of analytic derivatives (central differences, step 1e-6), absolute.
FINITE_DIFFERENCE = 1e-6
#: pinocchio identities (crba, nle, gravity) vs the path coefficients, absolute [N·m].
PINOCCHIO_IDENTITY = 1e-9
#: a benchmark row against `cvxtopp solve --json` for the same scenario (same code path: equal up to rounding).
BENCH_VS_CLI_REL = 1e-9
#: maximum velocity curve (bisection) against an LP solved point by point, relative to b.
MVC_VS_LP_REL = 1e-6
#: torques recomputed by pinocchio RNEA + friction from (s, ṡ) alone vs their limits, relative to τmax.
FRICTION_RECHECK_REL = 1e-6
#: convex–concave / linearised-pass durations may rise by at most this relative amount (solver accuracy).
CCP_MONOTONE_REL = 1e-8
#: ordering of durations frictionless ≤ Coulomb ≤ Coulomb + viscous holds up to this relative slack.
FRICTION_ORDER_REL = 1e-7
#: soundness of the linearised stage rows: true row excess where the linear rows hold (normalised).
LINEARISATION_SOUND = 1e-12
#: a linearised TOPP-RA pass may end the passes by rising this much (the greedy pass is not an optimiser;
#: 9.2e-6 measured on the two-link circle, N=100, midpoint).
RA_PASS_RISE_REL = 1e-4
#: degenerate paths: duration invariance under s ↦ λs, the √ε law of tiny motions, T = L/sd_max (relative).
DEGENERATE_SCALING_REL = 1e-6
#: trajectory: final sample time vs Result.duration (same sum, different order of additions), relative.
FINAL_TIME_REL = 1e-12
#: trajectory: the continuous object at the sample times vs its samples and vs the sampled time law (same
#: arithmetic, rounding only), relative.
TRAJECTORY_VS_SAMPLES = 1e-12
#: trajectory: central differences of q(t), q̇(t) (step 1e-4 of the interval's duration, inside intervals) vs
#: q̇, q̈, relative to the largest |q̇|, |q̈|: truncation h²|q⃛|/6 plus rounding ε|q|/h, measured 2e-10 to 6e-10.
TRAJECTORY_FD_REL = 1e-8
#: socp durations of equivalent problems (s in other units) at Clarabel's default tolerances: measured spread
#: 4e-6 relative at N=60 on a two-link path (the SOCP optimum itself is only that accurate).
SOCP_ACCURACY_REL = 2e-5
#: toppra-lp vs toppra (seidel) on a joint-space cusp (q′ = 0 for all joints): measured 8e-6 (N=60) and
#: 1.4e-5 (N=61); toppra-lp's CVXPY and exact backends agree with each other to 2e-7 there.
CUSP_ORACLE_REL = 5e-5
#: toppra-lp (trimmed targets) vs the SOCP on that cusp: measured 1.5e-4 (N=60: the SOCP's feasibility polish
#: moves b by 1.3 % there, toppra-lp is the shorter) and 1.6e-6 (N=61).
CUSP_SOCP_REL = 5e-4
#: toppra-lp vs the SOCP where the plain greedy pass stalls (arm6, random:5, no velocity limits, N=500):
#: measured 3.0e-7 with either stage solver (the plain pass: 7.9e-3, three stops).
STALL_SOCP_REL = 2e-6
#: exact stage LPs (Fourier–Motzkin) and the MVC projection vs scipy's HiGHS, absolute (rows normalised, b = O(1)).
EXACT_VS_HIGHS = 1e-9
#: exact backend vs the CVXPY+Clarabel stage path: sets and profile, absolute, relative to max(1, max|K|).
EXACT_VS_CVXPY_SETS = 1e-9
#: exact backend's whole-pass kernels vs its own per-LP interface (same arithmetic, rounding only).
EXACT_KERNELS = 1e-12
#: Clarabel data-update stage path vs CVXPY's DPP re-solve (default tolerances 1e-8), sets, relative.
IPM_SETS = 1e-7
#: a fast path (direct Clarabel SOCP, data-update stage LPs, exact backend) leaves durations unchanged to this.
FAST_PATH_DURATION_REL = 1e-6
#: smoothing: identities of the Bezier curve (endpoints, weight-1 form, conic radius), absolute.
CURVE_IDENTITY = 1e-12
#: smoothing: duration penalty of a smoothed profile over its base, relative (seed: improved-bezier +1.26 %).
SMOOTH_PENALTY_MAX = 0.02
#: smoothing: largest torque jump of a smoothed seed profile (the whole profile: switches and kinks), in τmax.
SMOOTH_JUMP_MAX = 0.1
#: smooth-socp at δ = improved-bezier's jump: its optimum ≤ the smoothed profile's duration (a feasible point
#: of the same SOCP) up to Clarabel's accuracy, and its own jump ≤ δ up to the same slack, relative.
SMOOTH_SOCP_REL = 1e-6
#: property tests: a toppra-lp duration more than this far above the SOCP's (same grid) must carry Result.stalls.
GREEDY_GAP_FLAG = 0.5

#: a certified result's largest excess of any limit between grid points (cvxtopp.feasibility.CONTINUOUS_LIMIT)
CONTINUOUS_LIMIT = 1e-6

#: end-effector speed limits (issue 15): the limit binds somewhere, the largest ‖v_ee‖/v_max sampled every 1 ms
#: (pinocchio getFrameVelocity) is at least 1 − this
EE_SPEED_BINDS = 1e-4
#: a user row that restates a built-in limit: the same rows up to rounding, so the same duration on one grid
#: (measured ≤ 7e-11 relative over the five socp / toppra-lp back ends, arm6 random:1, N = 200)
USER_ROW_SAME_REL = 1e-9
#: an objective's optimal value against copp-py's copp2_socp (time, linear) or an independent CVXPY model (thermal,
#: torque variation) on the same grid and rows, relative.
OBJECTIVE_ORACLE_REL = 1e-6
#: an objective's value function against copp-py's own evaluation (objective_terms) of the same profile, relative.
OBJECTIVE_VALUE_REL = 1e-9
#: time–energy trade-off: T rises and E falls with the energy weight, up to this relative slack (solver accuracy).
PARETO_MONOTONE_REL = 1e-8
#: the λ → 0 end of time + λ·thermal against the time-optimal duration, relative.
PARETO_TIME_LIMIT_REL = 1e-7
#: jerk-scp: the independent dense check of the returned law (joint jerk, torque) against the limits, relative.
JERK_DENSE_REL = 1e-6
#: jerk-scp's duration against copp-py's copp3_socp (iterated) on the same grid, relative: within 1 % or shorter.
JERK_COPP3_REL = 1e-2
#: jerk-scp against the closed-form minimum time of a jerk-only rest-to-rest motion (bang-bang jerk):
#: T* ≤ T ≤ (1 + this)·T*; the discretised law approaches the continuous one as N grows.
JERK_CLOSED_FORM_REL = 2e-2
#: a finite difference of q̈(t) (central, from the trajectory's samples) against the law's q⃛(t), relative to
#: the jerk limit, away from the nodes (where q⃛ jumps).
JERK_FD_REL = 1e-3
