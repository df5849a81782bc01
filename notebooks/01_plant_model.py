# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 1 · Plant model of the differential cylinder, Eqs. (1)–(8)
#
# This notebook rebuilds every equation of the cylinder model from Newton's
# second law and the mass balance of each chamber, and checks the machine's
# model (`design/model.py`) against that derivation. Where the printed paper
# differs, the cell names the entry of `docs/errata.md` by equation number.
#
# **How the equations are shown.** Nothing below is typed by hand as LaTeX.
# Two renderings come out of the CasADi graph itself
# (`design.analysis.symbolic_latex.function_to_sympy` replays CasADi's instruction
# list, the same list the C code generator walks):
#
# * *parametric*: the unchanged builder `build_cylinder_model` is run on a copy
#   of the parameters whose physical fields are CasADi symbols ($A_k$,
#   $\alpha$, $E'$, …), so the equations read like the paper;
# * *numeric*: `design.plant_rhs`, the very `casadi.Function` code generation
#   emits, with its numeric coefficients.
#
# An assert ties the two together on random states, so the parametric form is
# provably the expression the C is generated from.
#
# State $x = [x_p, v_p, p_A, p_B]$ (m, m/s, Pa, Pa), valve input
# $u \in [-1, 1]$; positive $F_\mathrm{ext}$ opposes positive motion. SI inside,
# bar and mm only on plot axes.

# %%
import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Markdown, display

from design import build_design, load_params
from design.analysis.design_loop import plant_step_with_friction_function
from design.analysis.symbolic_latex import (
    SymbolicCylinder,
    display_math,
    function_to_sympy,
    state_symbols,
)
from design.machine import notebook_params_file
from design.model import valve_pressure_drops
from design.parameters import BAR

params = load_params(notebook_params_file())  # the machine's with HYDROSMC_MACHINE
design = build_design(params)

# %% [markdown]
# ## Parameters (Table 1 and the test bench)
#
# All numbers come from `design/params/paper_bench.toml` through
# `load_params()`, the one source of truth; the table below is printed from
# the loaded object, in SI (pressures also in bar for reading).

# %%
TABLE = [  # attribute, symbol, SI unit, meaning
    ("piston_area", "$A_k$", "m²", "piston area, chamber A"),
    ("area_ratio", r"$\alpha$", "–", "area of chamber B / $A_k$"),
    ("leakage_coefficient", "$K_{li}$", "m³/(s Pa)", "internal leakage A → B"),
    ("bulk_modulus", "$E'$", "Pa", "effective bulk modulus"),
    ("moving_mass", "$m_k$", "kg", "piston, rod and oil"),
    ("flow_coefficient", "$c_v$", "m⁴/(s √N)", "valve flow coefficient"),
    ("dead_volume_a", "$V_{A0}$", "m³", "dead volume A (at $x_p = 0$)"),
    ("dead_volume_b", "$V_{B0}$", "m³", r"dead volume B (at $x_p = x_{p,\max}$)"),
    ("stroke", r"$x_{p,\max}$", "m", "stroke"),
    ("supply_pressure", "$p_s$", "Pa", "supply pressure"),
    ("tank_pressure", "$p_t$", "Pa", "tank pressure (gauge)"),
    ("sample_time", r"$\tau$", "s", "PLC sample time"),
]
rows = ["| symbol | value (SI) | unit | meaning |", "|---|---|---|---|"]
for attribute, symbol, unit, meaning in TABLE:
    value = getattr(params, attribute)
    extra = f" ({value / BAR:g} bar)" if unit == "Pa" and "pressure" in attribute else ""
    rows.append(f"| {symbol} | {value:.5g}{extra} | {unit} | {meaning} |")
display(Markdown("\n".join(rows)))

# %% [markdown]
# ## The machine's model, parametric
#
# `SymbolicCylinder` replaces the physical fields of `Params` by CasADi
# symbols and runs `build_cylinder_model`, the same function `build_design`
# calls, on them.
# The chamber volumes are abbreviated with
# $\kappa_A = E'/V_A(x_p)$, $\kappa_B = E'/V_B(x_p)$ as in the paper, by
# substituting the machine's own volume expressions.

# %%
cylinder = SymbolicCylinder(params)
symbolic, model, to_sympy, with_kappa = (cylinder.symbolic, cylinder.model,
                                         cylinder.to_sympy, cylinder.with_kappa)
X = cylinder.x
x_p, v_p, p_A, p_B = X
u, F_ext, F_r = cylinder.u, cylinder.F_ext, cylinder.F_r
P = cylinder.p
A_k, alpha, K_li, E = P["piston_area"], P["area_ratio"], P["leakage_coefficient"], P["bulk_modulus"]
m_k, c_v = P["moving_mass"], P["flow_coefficient"]
p_s, p_t = P["supply_pressure"], P["tank_pressure"]
V_A0, V_B0, x_max = P["dead_volume_a"], P["dead_volume_b"], P["stroke"]
V_A, V_B = cylinder.volume_a, cylinder.volume_b
kappa_A, kappa_B = cylinder.kappa_a, cylinder.kappa_b
rhs = to_sympy(model.rhs)
display(display_math(V_A, "V_A"), display_math(V_B, "V_B"))
display(display_math(with_kappa(rhs), r"\dot x"))

# %% [markdown]
# ## Newton's second law, Eq. (1)
#
# Forces on the piston in the direction of $x_p$: the pressure in A pushes on
# $A_k$, the pressure in B on the annulus $\alpha A_k$ the other way, friction
# $F_r$ and load $F_\mathrm{ext}$ oppose positive motion:
#
# $$ m_k \dot v_p = A_k (p_A - \alpha p_B) - F_r - F_\mathrm{ext}. $$
#
# The machine's second row times $m_k$ must be exactly this force balance.
# The perturbation vector $\Delta$ enters $\dot x$, so it has the units of
# $\dot v_p$ (m/s²), i.e. it carries the factor $1/m_k$; the print's (8) has
# none (**erratum (8)**).

# %%
newton_residual = m_k * rhs[1] - (A_k * (p_A - alpha * p_B) - F_r - F_ext)
assert sp.simplify(newton_residual) == 0, newton_residual

perturbation = to_sympy(model.perturbation)
printed_perturbation_row = -(F_r + F_ext)           # Eq. (8) as printed, in N
display(display_math(perturbation, r"\Delta"))
assert sp.simplify(perturbation[1] - printed_perturbation_row / m_k) == 0
assert sp.simplify(perturbation[1] - printed_perturbation_row) != 0   # erratum (8)

# %% [markdown]
# ## Chamber volumes, Eqs. (7a), (7b)
#
# Chamber A is at its dead volume at $x_p = 0$ and grows with $A_k x_p$;
# chamber B is at its dead volume at full extension $x_p = x_{p,\max}$ and
# shrinks with $\alpha A_k$ per metre of extension. The print's (7b)
# $V_B = V_{B0} + x_1 \alpha A_k$ lets B grow as the piston extends, which
# would create oil out of nothing as the piston moves (**erratum (7b)**).

# %%
assert sp.simplify(sp.diff(V_A, x_p) - A_k) == 0
assert sp.simplify(sp.diff(V_B, x_p) + alpha * A_k) == 0          # B shrinks
assert sp.simplify(V_A.subs(x_p, 0) - V_A0) == 0
assert sp.simplify(V_B.subs(x_p, x_max) - V_B0) == 0
printed_V_B = V_B0 + x_p * alpha * A_k                             # Eq. (7b) as printed
assert sp.simplify(sp.diff(printed_V_B, x_p) - sp.diff(V_B, x_p)) != 0   # erratum (7b)

# %% [markdown]
# ## Mass balance of each chamber, Eq. (3) with (4)
#
# For a compressible oil with bulk modulus $E'$ (so $d\rho/\rho = dp/E'$) the
# mass balance of a chamber of volume $V$ reads
#
# $$ \frac{V}{E'} \dot p = Q_\mathrm{in} - Q_\mathrm{out} - \dot V . $$
#
# * Chamber A: $Q_\mathrm{in} = Q_A = c_v u \sqrt{\xi_3}$ from the valve,
#   $Q_\mathrm{out} = K_{li}(p_A - p_B)$ leaks across the piston to B,
#   $\dot V_A = A_k v_p$.
# * Chamber B: the same leakage $K_{li}(p_A - p_B)$ *arrives*, the valve takes
#   $c_v u \sqrt{\xi_4}$ out (to tank for $u \ge 0$), $\dot V_B = -\alpha A_k v_p$.
#
# The asserts multiply the machine's $\dot p_A$, $\dot p_B$ by $V/E'$ and
# compare with these balances, on both valve branches (a positive and a
# negative symbol for $u$ select the branch). The print's (3) lets the leakage
# leave *both* chambers ($-K_{lj}(x_3 - x_4)$ in row 4), i.e. oil disappears
# (**erratum (3)**); the machine's leakage out of A equals the leakage into B.

# %%
u_pos, u_neg = sp.Symbol("u_+", positive=True), sp.Symbol("u_-", negative=True)
xi_3_ext, xi_4_ext = (to_sympy(xi) for xi in
                      valve_pressure_drops(symbolic.params, model.x[2], model.x[3], 1.0))
xi_3_ret, xi_4_ret = (to_sympy(xi) for xi in
                      valve_pressure_drops(symbolic.params, model.x[2], model.x[3], -1.0))
leakage = K_li * (p_A - p_B)
for u_branch, xi_3, xi_4 in ((u_pos, xi_3_ext, xi_4_ext), (u_neg, xi_3_ret, xi_4_ret)):
    branch = rhs.subs(u, u_branch)
    balance_a = V_A / E * branch[2] - (c_v * u_branch * sp.sqrt(xi_3) - leakage - A_k * v_p)
    balance_b = V_B / E * branch[3] - (leakage - c_v * u_branch * sp.sqrt(xi_4) + alpha * A_k * v_p)
    assert sp.simplify(balance_a) == 0, balance_a
    assert sp.simplify(balance_b) == 0, balance_b

# Oil lost to leakage in total (A -> B is internal): zero for the machine,
# -2 K_li (p_A - p_B) for the printed row 4.
machine_leak_out_a = -sp.diff(V_A / E * rhs[2], K_li) * K_li
machine_leak_in_b = sp.diff(V_B / E * rhs[3], K_li) * K_li
assert sp.simplify(machine_leak_out_a - machine_leak_in_b) == 0
printed_row_4 = kappa_B * (alpha * A_k * v_p - K_li * (p_A - p_B))  # Eq. (3), row 4 as printed
printed_leak_in_b = sp.diff(printed_row_4 / kappa_B, K_li) * K_li
assert sp.simplify(machine_leak_out_a - printed_leak_in_b) != 0        # erratum (3)

# %% [markdown]
# ## Valve, Eqs. (4)–(6)
#
# The sign of $u$ selects the metering edges: for $u \ge 0$ supply feeds A
# ($\xi_3 = p_s - p_A$) and B drains to tank ($\xi_4 = p_B - p_t$); for
# $u < 0$ the reverse ($\xi_3 = p_A - p_t$, $\xi_4 = p_s - p_B$; the print's
# (6) reads $p_5$ for $p_s$, **erratum (6)**). The machine clamps $\xi$ at zero
# before the root, so the design model stays finite when an integrator
# overshoots the supply or tank pressure. Below, the input vector field $g$
# for both flow directions:

# %%
g_extend = with_kappa(to_sympy(model.g_extend))
g_retract = with_kappa(to_sympy(model.g_retract))
display(display_math(g_extend, r"g(x)\big|_{u \ge 0}"),
        display_math(g_retract, r"g(x)\big|_{u < 0}"))
assert sp.simplify(xi_3_ext - sp.Max(0, p_s - p_A)) == 0
assert sp.simplify(xi_4_ext - sp.Max(0, p_B - p_t)) == 0
assert sp.simplify(xi_3_ret - sp.Max(0, p_A - p_t)) == 0
assert sp.simplify(xi_4_ret - sp.Max(0, p_s - p_B)) == 0

# %% [markdown]
# ## The function code generation emits, numerically
#
# `design.plant_rhs` with its numeric coefficients (rounded to 5 digits for
# reading only). The assert evaluates the parametric form above at the
# parameter values and compares it with `design.plant_rhs` on random physical
# states and inputs.

# %%
x_sym = state_symbols()
numeric_rhs = function_to_sympy(design.plant_rhs, {"x": x_sym, "u": [u], "F_ext": [F_ext],
                                                   "F_r": [F_r]})["dx"]
display(display_math(numeric_rhs.applyfunc(sp.piecewise_fold), r"\dot x"))

parametric_at_values = sp.lambdify([*X, u, F_ext, F_r],
                                   rhs.subs(symbolic.numeric_substitution), "numpy")
rng = np.random.default_rng(1)
for _ in range(50):
    state = np.array([rng.uniform(0, params.stroke), rng.uniform(-0.3, 0.3),
                      *rng.uniform(params.tank_pressure, params.supply_pressure, 2)])
    u_val, load, friction = rng.uniform(-1, 1), rng.uniform(-1e3, 1e3), rng.uniform(-50, 50)
    reference = np.asarray(design.plant_rhs(state, u_val, load, friction)).ravel()
    got = np.array(parametric_at_values(*state, u_val, load, friction), dtype=float).ravel()
    # same formula, constants multiplied in a different order: round-off only
    np.testing.assert_allclose(got, reference, rtol=1e-10, atol=1e-9)

# %% [markdown]
# ## Hydraulic eigenfrequency
#
# At rest with the valve closed ($u = 0$) and no friction, the linearised
# model is a mass on two oil springs. Each chamber is a spring of stiffness
# $E' A^2 / V$ on its own area, so
#
# $$ \omega_h^2 = \frac{E' A_k^2}{m_k}\left(\frac{1}{V_A} + \frac{\alpha^2}{V_B}\right). $$
#
# The machine's Jacobian at mid-stroke must have a pair of eigenvalues at
# $\pm j\omega_h$ (leakage adds a damping of order $K_{li}E'/V \approx 0.3$ 1/s).

# %%
jacobian = ca.Function("plant_jacobian", [design.model.x, design.model.u],
                       [ca.jacobian(design.model.f + design.model.g * design.model.u,
                                    design.model.x)])
x_mid = 0.5 * params.stroke
p_b_rest = 0.5 * params.supply_pressure
rest = np.array([x_mid, 0.0, params.area_ratio * p_b_rest, p_b_rest])   # force balance
eigenvalues = np.linalg.eigvals(np.asarray(jacobian(rest, 0.0)))
v_a = params.dead_volume_a + params.piston_area * x_mid
v_b = params.dead_volume_b + params.area_ratio * params.piston_area * (params.stroke - x_mid)
omega_h = np.sqrt(params.bulk_modulus * params.piston_area ** 2 / params.moving_mass
                  * (1 / v_a + params.area_ratio ** 2 / v_b))
oscillatory = eigenvalues[np.argmax(eigenvalues.imag)]
display(Markdown(f"Eigenvalues: {np.array2string(eigenvalues, precision=4)} 1/s; "
                 rf"$\omega_h$ = {omega_h:.1f} rad/s ({omega_h / 2 / np.pi:.1f} Hz)."))
# leakage shifts the frequency only at second order: (0.3 / 1e3)^2 ~ 1e-7
assert abs(oscillatory.imag / omega_h - 1) < 1e-4
assert abs(oscillatory.real) < 1.0     # damping from leakage only, ~0.3 1/s

# %% [markdown]
# ## Open-loop step response
#
# The valve is opened from rest at mid-stroke to $u = +0.1$ and $u = -0.1$,
# with the identified friction model (21) acting and no load. The plant is the
# design model stepped by `design.analysis.design_loop.plant_step_with_friction_function`
# (RK4 substeps over each 1 ms sample, friction evaluated at every stage).
#
# After the hydraulic transient the piston moves at a constant velocity. That
# velocity follows from the steady state of the balances above with the
# leakage neglected: $A_k v = c_v u \sqrt{p_s - p_A}$ and
# $\alpha A_k v = c_v u \sqrt{p_B - p_t}$ (extending), and the force balance
# $A_k (p_A - \alpha p_B) = \nu v + F_{c0}$, which give the quadratic
#
# $$ (1 + \alpha^3)\frac{A_k^3}{c_v^2 u^2} v^2 + \nu v + F_{c0} - A_k (p_s - \alpha p_t) = 0 , $$
#
# and for retraction the same with $A_k(\alpha p_s - p_t)$ and $|v|$. Without
# friction the ratio of the two speeds is $1/\sqrt{\alpha}$ for $p_t = 0$: the
# differential cylinder extends faster than it retracts for the same $|u|$.

# %%
# 0.4 s on the bench; a machine gets the time its oil column needs to settle under the
# viscous friction's damping (decay rate nu / (2 m_k)): 25 time constants
samples = max(400, int(np.ceil(25 * 2 * params.moving_mass
                                / max(params.friction_viscous, 1e-9) / params.sample_time)))
plant_step = plant_step_with_friction_function(design, params.friction_viscous,
                                               params.friction_coulomb)
trajectory = plant_step.mapaccum("open_loop", samples)
time = params.sample_time * np.arange(samples + 1)


def simulate(u_value):
    states = np.asarray(trajectory(rest, u_value * np.ones((1, samples)), np.zeros((1, samples))))
    return np.hstack([rest[:, None], states])


def steady_velocity(u_value):
    """Root of the quadratic above (leakage neglected) [m/s]."""
    a = params.area_ratio
    drive = (params.supply_pressure - a * params.tank_pressure if u_value > 0
             else a * params.supply_pressure - params.tank_pressure)
    quadratic = (1 + a ** 3) * params.piston_area ** 3 / (params.flow_coefficient * u_value) ** 2
    coefficients = [quadratic, params.friction_viscous,
                    params.friction_coulomb - params.piston_area * drive]
    speed = max(np.roots(coefficients).real)
    return np.sign(u_value) * speed


runs = {u_value: simulate(u_value) for u_value in (0.1, -0.1)}
fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
for (u_value, states), color in zip(runs.items(), ("C0", "C1"), strict=True):
    label = f"u = {u_value:+.1f}"
    axes[0].plot(time, states[0] * 1e3, color=color, label=label)
    axes[1].plot(time, states[1] * 1e3, color=color, label=label)
    axes[1].axhline(steady_velocity(u_value) * 1e3, color="k", lw=0.8, ls="--")
    axes[2].plot(time, states[2] / BAR, color=color, label=f"$p_A$, {label}")
    axes[2].plot(time, states[3] / BAR, color=color, ls=":", label=f"$p_B$, {label}")
axes[0].set_ylabel("piston position $x_p$ [mm]")
axes[1].set_ylabel("piston velocity $v_p$ [mm/s]")
axes[2].set_ylabel("chamber pressure [bar]")
axes[2].set_xlabel("time $t$ [s]")
axes[1].set_title("dashed: steady-state velocity from the balances (leakage neglected)",
                  fontsize=9)
for ax in axes:
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
fig.tight_layout()
plt.show()

# %% [markdown]
# The velocity settles within a few hydraulic periods, while the pressure
# *level* keeps drifting slowly: with the force fixed by the motion, only one
# combination of $p_A, p_B$ is pinned, the other is the slow first-order
# internal dynamics that the force linearisation of notebook 2 leaves
# unobservable.
#
# The leakage neglected in the quadratic is $K_{li}|p_A - p_B|$ against a
# flow $A_k |v|$; the tolerance of the check is three times that ratio (and at
# least 1e-6, the steady state's round-off, for a cylinder without leakage).

# %%
for u_value, states in runs.items():
    v_final = states[1, -50:].mean()
    leak_ratio = (params.leakage_coefficient * abs(states[2, -1] - states[3, -1])
                  / (params.piston_area * abs(v_final)))
    predicted = steady_velocity(u_value)
    display(Markdown(f"u = {u_value:+.1f}: simulated {v_final * 1e3:.2f} mm/s, "
                     f"balances {predicted * 1e3:.2f} mm/s, leakage/flow {leak_ratio:.2%}"))
    assert abs(v_final / predicted - 1) < max(3 * leak_ratio, 1e-6)
    assert np.ptp(states[1, -50:]) < 1e-3 * abs(v_final)    # transient has died out
ratio = runs[0.1][1, -50:].mean() / -runs[-0.1][1, -50:].mean()
# friction and leakage move the ratio away from 1/sqrt(alpha) by a few percent
assert abs(ratio * np.sqrt(params.area_ratio) - 1) < 0.05
display(Markdown(rf"extend / retract speed ratio {ratio:.3f}, "
                 rf"$1/\sqrt{{\alpha}}$ = {1 / np.sqrt(params.area_ratio):.3f}"))
