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
# # 2 · Exact linearization of the force, Eqs. (9)–(13)
#
# The output of the pressure subsystem is the hydraulic force
# $h_F(x) = A_k (p_A - \alpha p_B)$, Eq. (9). Its time derivative along the
# model $\dot x = f(x) + g(x)u$ is
#
# $$ \dot h_F = \underbrace{\frac{\partial h_F}{\partial x} f(x)}_{L_f h_F}
#   + \underbrace{\frac{\partial h_F}{\partial x} g(x)}_{L_g h_F}\, u, \qquad (10)$$
#
# and since $L_g h_F \neq 0$ the law
# $u = (v - L_f h_F)/L_g h_F$, Eq. (11), gives $\dot h_F = v$, Eq. (13).
#
# `design/linearization.py` lets CasADi compute both Lie derivatives
# (`jtimes`: the directional derivative of $h_F$ along the field). Below they
# are shown **as the machine derives them** (sympy replay of the CasADi graph,
# see notebook 1), next to the printed (12a), (12b), a hand derivation, and
# the errata entry for each difference.
#
# Errata are cited by equation number; `docs/errata.md` lists them as
# E-(number) with the test that pins each.

# %%
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Markdown, display

from design import build_design, load_params
from design.analysis.symbolic_latex import (
    SymbolicCylinder,
    display_math,
    function_to_sympy,
    state_symbols,
)
from design.linearization import lie_derivative
from design.machine import notebook_params_file
from design.parameters import BAR

params = load_params(notebook_params_file())  # the machine's with HYDROSMC_MACHINE
design = build_design(params)
cylinder = SymbolicCylinder(params)
model = cylinder.model
x_p, v_p, p_A, p_B = cylinder.x
P = cylinder.p
A_k, alpha, K_li, c_v = (P["piston_area"], P["area_ratio"], P["leakage_coefficient"],
                         P["flow_coefficient"])
p_s, p_t = P["supply_pressure"], P["tank_pressure"]
kappa_A, kappa_B = cylinder.kappa_a, cylinder.kappa_b
xi_3, xi_4 = sp.symbols(r"\xi_3 \xi_4", nonnegative=True)

# %% [markdown]
# ## The machine's Lie derivatives
#
# `lie_derivative(h_F, x, field)` of the design, applied to the model built on
# symbolic parameters.

# %%
h_F = cylinder.to_sympy(model.h_F)
lie_f = cylinder.to_sympy(lie_derivative(model.h_F, model.x, model.f))
lie_g_extend = cylinder.to_sympy(lie_derivative(model.h_F, model.x, model.g_extend))
lie_g_retract = cylinder.to_sympy(lie_derivative(model.h_F, model.x, model.g_retract))


def readable(expression):
    """kappa abbreviations, valve drops as xi_3, xi_4, terms collected by v_p."""
    expression = cylinder.with_kappa(expression)
    expression = expression.subs({sp.Max(0, p_s - p_A): xi_3, sp.Max(0, p_B - p_t): xi_4,
                                  sp.Max(0, p_A - p_t): xi_3, sp.Max(0, p_s - p_B): xi_4})
    return sp.collect(sp.expand(expression), [v_p, K_li], sp.factor)


display(display_math(h_F, "h_F"))
display(display_math(readable(lie_f), r"\mathcal{L}_f h_F"))
display(display_math(readable(lie_g_extend), r"\mathcal{L}_g h_F\big|_{u\ge 0}"))
display(display_math(readable(lie_g_retract), r"\mathcal{L}_g h_F\big|_{u< 0}"))
display(Markdown(r"with $\xi_3 = \max(0, p_s - p_A)$, $\xi_4 = \max(0, p_B - p_t)$ for "
                 r"$u \ge 0$ and $\xi_3 = \max(0, p_A - p_t)$, $\xi_4 = \max(0, p_s - p_B)$ "
                 r"for $u < 0$."))

# %% [markdown]
# ## Derivation by hand
#
# $\partial h_F / \partial x = [0,\ 0,\ A_k,\ -\alpha A_k]$, so only the
# pressure rows of $f$ and $g$ matter. With the mass balances of notebook 1,
# $\dot p_A = \kappa_A(-A_k v_p - K_{li}(p_A - p_B)) + \kappa_A c_v \sqrt{\xi_3}\,u$
# and $\dot p_B = \kappa_B(\alpha A_k v_p + K_{li}(p_A - p_B)) - \kappa_B c_v \sqrt{\xi_4}\,u$:
#
# $$ \mathcal{L}_f h_F = A_k \kappa_A(-A_k v_p - K_{li}\Delta p)
#    - \alpha A_k \kappa_B (\alpha A_k v_p + K_{li}\Delta p)
#  = -A_k^2 (\kappa_A + \alpha^2 \kappa_B)\, v_p - A_k K_{li} (\kappa_A + \alpha\kappa_B)\,\Delta p ,$$
#
# $$ \mathcal{L}_g h_F = A_k c_v \left(\kappa_A \sqrt{\xi_3} + \alpha \kappa_B \sqrt{\xi_4}\right),$$
#
# with $\Delta p = p_A - p_B$. The asserts check that the machine's result is
# *identically* this closed form.

# %%
delta_p = p_A - p_B
derived_lie_f = (-A_k ** 2 * (kappa_A + alpha ** 2 * kappa_B) * v_p
                 - A_k * K_li * (kappa_A + alpha * kappa_B) * delta_p)


def derived_lie_g(xi_a, xi_b):
    return A_k * c_v * (kappa_A * sp.sqrt(xi_a) + alpha * kappa_B * sp.sqrt(xi_b))


assert sp.simplify(cylinder.with_kappa(lie_f) - derived_lie_f) == 0
assert sp.simplify(cylinder.with_kappa(lie_g_extend)
                   - derived_lie_g(sp.Max(0, p_s - p_A), sp.Max(0, p_B - p_t))) == 0
assert sp.simplify(cylinder.with_kappa(lie_g_retract)
                   - derived_lie_g(sp.Max(0, p_A - p_t), sp.Max(0, p_s - p_B))) == 0

# %% [markdown]
# ## Side by side with the print
#
# | | printed | machine (= derived) |
# |---|---|---|
# | (12a) | $A_k\left(K_{li}(x_3 - x_4) - A_k x_2\right)\left(\kappa_A + \alpha^2\kappa_B\right)$ | $-A_k^2(\kappa_A + \alpha^2\kappa_B)v_p - A_k K_{li}(\kappa_A + \alpha\kappa_B)(p_A - p_B)$ |
# | (12b) | $A_k c_v\left(\kappa_A\sqrt{\xi_3} + \alpha A_k \kappa_B\sqrt{\xi_4}\right)$ | $A_k c_v\left(\kappa_A\sqrt{\xi_3} + \alpha\kappa_B\sqrt{\xi_4}\right)$ |
#
# * **Erratum (12a).** The velocity term agrees. The leakage term has the
#   wrong sign and $\alpha^2$ where $\alpha$ belongs: leakage *lowers* the
#   force ($p_A$ falls, $p_B$ rises, and $p_B$ acts on $\alpha A_k$ only). Not
#   even the print's own (3), with its leakage leaving both chambers, gives
#   (12a); that would give $-A_k K_{li}(\kappa_A - \alpha\kappa_B)\Delta p$.
# * **Erratum (12b).** The second term carries an extra factor $A_k$: the
#   two terms of a sum would then have different units (N/s vs N m²/s), and the
#   B-side flow would count $5\cdot 10^3$ times too little.
#
# The printed expressions are typed in below only to be compared.

# %%
printed_12a = A_k * (K_li * delta_p - A_k * v_p) * (kappa_A + alpha ** 2 * kappa_B)
printed_12b = A_k * c_v * (kappa_A * sp.sqrt(xi_3) + alpha * A_k * kappa_B * sp.sqrt(xi_4))
machine_lie_g = derived_lie_g(xi_3, xi_4)

difference_12a = sp.factor(sp.expand(printed_12a - derived_lie_f))
difference_12b = sp.factor(sp.expand(printed_12b - machine_lie_g))
display(display_math(difference_12a, r"(12a)_\mathrm{printed} - \mathcal{L}_f h_F"))
display(display_math(difference_12b, r"(12b)_\mathrm{printed} - \mathcal{L}_g h_F"))
assert sp.simplify(difference_12a) != 0 and sp.simplify(difference_12b) != 0
# the velocity parts agree: the difference is pure leakage
assert sp.diff(difference_12a, v_p) == 0
# the print's own f of Eq. (3) (leakage leaving B as well) would not give (12a) either
printed_f_lie = (A_k * kappa_A * (-A_k * v_p - K_li * delta_p)
                 - alpha * A_k * kappa_B * (alpha * A_k * v_p - K_li * delta_p))
assert sp.simplify(sp.expand(printed_f_lie - printed_12a)) != 0

# %% [markdown]
# Numerically, at a representative state (mid-stroke, 50 mm/s, 30 bar / 20 bar,
# valve opening for extension). The machine values come from `design.lie_f_h`
# and `design.lie_g_h`, the functions the C is generated from.

# %%
state = np.array([0.5 * params.stroke, 0.05, 30 * BAR, 20 * BAR])
numbers = dict(zip(cylinder.symbolic.sympy_symbols, cylinder.symbolic.values, strict=True))
numbers.update({x_p: state[0], v_p: state[1], p_A: state[2], p_B: state[3]})
volume_a, volume_b = (float(v.subs(numbers)) for v in (cylinder.volume_a, cylinder.volume_b))
numbers.update({kappa_A: params.bulk_modulus / volume_a, kappa_B: params.bulk_modulus / volume_b,
                xi_3: params.supply_pressure - state[2], xi_4: state[3] - params.tank_pressure})

machine_f = float(design.lie_f_h(state))
machine_g = float(design.lie_g_h(state, 1.0))
values = {
    r"$\mathcal{L}_f h_F$ [N/s]": (machine_f, float(derived_lie_f.subs(numbers)),
                                   float(printed_12a.subs(numbers))),
    r"$\mathcal{L}_g h_F$ [N/s]": (machine_g, float(machine_lie_g.subs(numbers)),
                                   float(printed_12b.subs(numbers))),
}
rows = ["| | machine (`design`) | derived | printed |", "|---|---|---|---|"]
rows += [f"| {k} | {a:.6g} | {b:.6g} | {c:.6g} |" for k, (a, b, c) in values.items()]
display(Markdown("\n".join(rows)))
for name, (machine, derived, printed) in values.items():
    assert abs(derived / machine - 1) < 1e-12     # same formula: round-off only
    # the print is measurably different (in L_f h only through the leakage terms)
    if "L}_g" in name or params.leakage_coefficient > 0:
        assert abs(printed / machine - 1) > 1e-4

# %% [markdown]
# ## The functions code generation emits
#
# `design.lie_f_h(x)` and `design.lie_g_h(x, u)` with numeric coefficients
# (rounded to 5 digits for reading). The assert compares them with the
# parametric forms above on random states of the working range.

# %%
x_sym = state_symbols()
u = sp.Symbol("u", real=True)
numeric_lie_f = function_to_sympy(design.lie_f_h, {"x": x_sym})["Lf"][0]
numeric_lie_g = function_to_sympy(design.lie_g_h, {"x": x_sym, "u": [u]})["Lg"][0]
display(display_math(numeric_lie_f, r"\mathcal{L}_f h_F"))
display(display_math(sp.piecewise_fold(numeric_lie_g), r"\mathcal{L}_g h_F"))

substitution = cylinder.symbolic.numeric_substitution
parametric_f = sp.lambdify(cylinder.x, lie_f.subs(substitution), "numpy")
parametric_g = {+1: sp.lambdify(cylinder.x, lie_g_extend.subs(substitution), "numpy"),
                -1: sp.lambdify(cylinder.x, lie_g_retract.subs(substitution), "numpy")}
rng = np.random.default_rng(2)
for _ in range(100):
    x = np.array([rng.uniform(0, params.stroke), rng.uniform(-0.3, 0.3),
                  *rng.uniform(params.tank_pressure, params.supply_pressure, 2)])
    direction = rng.choice([-1, 1])
    # same formula, constants multiplied in another order: round-off only
    assert abs(parametric_f(*x) / float(design.lie_f_h(x)) - 1) < 1e-10
    assert abs(parametric_g[direction](*x) / float(design.lie_g_h(x, 0.5 * direction)) - 1) < 1e-10

# %% [markdown]
# ## Checks of (10) and (13) along the plant
#
# Independently of the Lie-derivative code, $\dot h_F$ can be computed as
# $\nabla h_F \cdot \dot x$ from the plant right-hand side `design.plant_rhs`.
# It must equal $L_f h_F + L_g h_F u$ (10) for any $u$, and, with $u$ from the
# law (11), `design.linearizing_input`, it must equal the new input $v$ (13)
# wherever $u$ stays inside the valve range and $L_g h_F$ is above its floor.

# %%
grad_h = np.array([0.0, 0.0, params.piston_area, -params.area_ratio * params.piston_area])
worst_10 = worst_13 = 0.0
rng = np.random.default_rng(3)
for _ in range(200):
    x = np.array([rng.uniform(0.02, params.stroke - 0.02), rng.uniform(-0.2, 0.2),
                  *rng.uniform(5 * BAR, params.supply_pressure - 5 * BAR, 2)])
    u_value = rng.uniform(-1, 1)
    h_dot = grad_h @ np.asarray(design.plant_rhs(x, u_value, 0.0, 0.0)).ravel()
    predicted = float(design.lie_f_h(x)) + float(design.lie_g_h(x, u_value)) * u_value
    worst_10 = max(worst_10, abs(h_dot - predicted) / max(abs(h_dot), 1.0))

    v = rng.uniform(-2e5, 2e5)                       # demanded force rate [N/s]
    u_law = float(design.linearizing_input(x, v))
    if abs(u_law) <= 1:
        h_dot = grad_h @ np.asarray(design.plant_rhs(x, u_law, 0.0, 0.0)).ravel()
        worst_13 = max(worst_13, abs(h_dot - v) / max(abs(v), 1.0))
display(Markdown(f"largest relative error of (10): {worst_10:.1e}, of (13): {worst_13:.1e}"))
# pressures ~1e6 Pa times areas ~1e-4: cancellation leaves ~1e-10 relative
assert worst_10 < 1e-9 and worst_13 < 1e-9

# %% [markdown]
# ## What the difference means, over the working range
#
# Left: the leakage term is all that separates (12a) from the machine; it is
# a constant offset in $v_p$ that matters only at slow motion, where it has
# the opposite sign (at rest the machine's force decays through the leak, the
# print's would grow). Right:
# (12b) nearly drops the B-side flow, so a law built on it would divide by a
# much smaller $L_g h_F$ and ask for more valve opening than needed. The
# machine's floor `lie_g_floor` (the smallest $L_g h_F$ the law divides by)
# is drawn dashed.

# %%
velocities = np.linspace(-2e-3, 2e-3, 81)      # zoom on slow motion, where leakage shows
p_a_grid = np.linspace(params.tank_pressure, params.supply_pressure, 201)
fig, (ax_f, ax_g) = plt.subplots(1, 2, figsize=(10, 4))
machine_f_curve = [float(design.lie_f_h([state[0], v, state[2], state[3]])) for v in velocities]
printed_f_curve = [float(printed_12a.subs({**numbers, v_p: v})) for v in velocities]
ax_f.plot(velocities * 1e3, machine_f_curve, label="machine")
ax_f.plot(velocities * 1e3, printed_f_curve, ls=":", label="printed (12a)")
ax_f.axhline(0, color="k", lw=0.5)
ax_f.axvline(0, color="k", lw=0.5)
ax_f.set_xlabel("piston velocity $v_p$ [mm/s]")
ax_f.set_ylabel(r"$\mathcal{L}_f h_F$ [N/s]")
ax_f.set_title(f"$p_A$ = {state[2] / BAR:.0f} bar, $p_B$ = {state[3] / BAR:.0f} bar, mid-stroke",
               fontsize=9)
ax_f.legend(fontsize=8)
for direction, label in ((1.0, r"$u \geq 0$"), (-1.0, r"$u < 0$")):
    machine_g_curve = [float(design.lie_g_h([state[0], 0.0, p, state[3]], direction))
                       for p in p_a_grid]
    xi_a = (params.supply_pressure - p_a_grid if direction > 0 else p_a_grid - params.tank_pressure)
    xi_b = (state[3] - params.tank_pressure if direction > 0 else params.supply_pressure - state[3])
    printed_curve = [float(printed_12b.subs({**numbers, xi_3: max(a, 0.0), xi_4: xi_b}))
                     for a in xi_a]
    line, = ax_g.plot(p_a_grid / BAR, np.array(machine_g_curve) / 1e6, label=f"machine, {label}")
    ax_g.plot(p_a_grid / BAR, np.array(printed_curve) / 1e6, ls=":", color=line.get_color(),
              label=f"printed (12b), {label}")
ax_g.axhline(design.lie.lie_g_floor / 1e6, color="k", ls="--", lw=0.8,
             label="floor of the law (11)")
ax_g.set_xlabel("chamber pressure $p_A$ [bar]")
ax_g.set_ylabel(r"$\mathcal{L}_g h_F$ [MN/s]")
ax_g.set_title(f"$p_B$ = {state[3] / BAR:.0f} bar, mid-stroke", fontsize=9)
ax_g.legend(fontsize=8)
for ax in (ax_f, ax_g):
    ax.grid(True, alpha=0.3)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## $L_g h_F > 0$: the law (11) is well defined
#
# Both branches are sums of square roots with positive factors, so
# $L_g h_F \ge 0$, with equality only when *both* metering edges have no
# pressure drop left. The machine therefore picks the branch from the sign of
# $v - L_f h_F$ (which is the sign of $u$) and divides by
# $\max(L_g h_F, \text{floor})$. Checked on a grid of the admissible box:

# %%
grid = np.linspace(params.tank_pressure, params.supply_pressure, 41)
smallest = min(float(design.lie_g_h([x, 0.0, pa, pb], d))
               for x in (0.0, params.stroke) for pa in grid for pb in grid for d in (1.0, -1.0)
               if not ((d > 0 and pa == params.supply_pressure and pb == params.tank_pressure)
                       or (d < 0 and pa == params.tank_pressure and pb == params.supply_pressure)))
display(Markdown(f"smallest $L_g h_F$ off the two dead corners: {smallest:.4g} N/s; "
                 f"floor {design.lie.lie_g_floor:.4g} N/s (the floor acts only within "
                 "about 0.5 bar of the dead corners)"))
assert smallest > 0
