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
# # 3 · Cascaded force / position control, Eqs. (14)–(20)
#
# With the linearizing law (11) the force obeys $\dot F_L = v$ (13). The
# cascade of Sect. 3.1 closes two loops around it:
#
# * inner force loop (14): $v = k_0 (F_{L,d} - F_L)$, so
#   $\tfrac{1}{k_0}\dot F_L + F_L = F_{L,d}$ (15), a first-order lag;
# * outer position loop (16):
#   $F_{L,d} = m_k \ddot x_{p,d} - k_v(v_p - \dot x_{p,d}) - k_p(x_p - x_{p,d}) + F_\mathrm{ext} + F_r$.
#
# This notebook shows the two laws as the machine has them (the functions
# code generation emits), derives the error dynamics (18) from them, and
# analyses the linear cascade with python-control through the helpers of
# `design/cascade.py`: poles and damping for the paper's gains and for the
# rule (19), a root locus over $k_0$, step and Bode plots, and what the
# analysis says about the choice of $k_0$ against $\omega_0$.
#
# Errata are cited by equation number; `docs/errata.md` lists them as
# E-(number) with the test that pins each.

# %%
import control
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Markdown, display

from design import build_design, load_params
from design.analysis.cascade_report import closed_loop_linearization
from design.analysis.symbolic_latex import display_math, function_to_sympy
from design.cascade import (
    cascade_characteristic_polynomial,
    cascade_closed_loop,
    gains_from_bandwidth,
    outer_loop_damping,
)
from design.machine import notebook_machine, notebook_params_file

params = load_params(notebook_params_file())  # the machine's with HYDROSMC_MACHINE
#: The paper's bench (no HYDROSMC_MACHINE): the claims about the paper's own numbers are
#: checked only there; on a machine "the paper's gains" are its parameter file's.
PAPER = notebook_machine() is None
design = build_design(params)
mass = params.moving_mass
k0_paper, kp_paper, kv_paper = params.force_gain, params.position_gain, params.velocity_gain

# %% [markdown]
# ## The laws as generated
#
# `design.force_reference` (16) and `design.force_loop` (14). The gains are
# run-time inputs (PLC parameters); the mass $m_k$ is compiled in, so it shows
# as a number.

# %%
names = ["x_p", "v_p", "x_d", "dx_d", "ddx_d", "F_ext", "F_r", "kp", "kv"]
latex_names = [r"x_p", r"v_p", r"x_{p,d}", r"\dot x_{p,d}", r"\ddot x_{p,d}",
               r"F_{\mathrm{ext}}", r"F_r", r"k_p", r"k_v"]
sym = {n: sp.Symbol(tex, real=True) for n, tex in zip(names, latex_names, strict=True)}
force_reference = function_to_sympy(design.force_reference, {n: [sym[n]] for n in names})["F_Ld"][0]
F_Ld, F_L, k0 = sp.symbols(r"F_{L\,d} F_L k_0", real=True)
force_loop = function_to_sympy(design.force_loop,
                               {"F_Ld": [F_Ld], "F_L": [F_L], "k0": [k0]})["v"][0]
display(display_math(force_reference, r"F_{L,d}"), display_math(force_loop, "v"))

# %% [markdown]
# ## Error dynamics (15) and (18) from the machine's laws
#
# Inner loop: with $\dot F_L = v$ and the machine's $v$, the residual of (15)
# must vanish. Outer loop: with Newton (17), $m_k \ddot x_p = F_L - F_r - F_\mathrm{ext}$,
# and $e = x_p - x_{p,d}$, the machine's $F_{L,d}$ must give
# $m_k\ddot e + k_v \dot e + k_p e = F_L - F_{L,d}$ (18): the load and friction
# terms of (16) cancel those of Newton exactly, so with a perfect inner loop
# ($F_L = F_{L,d}$) the error obeys a homogeneous second-order ODE.

# %%
assert sp.simplify(force_loop / k0 + F_L - F_Ld) == 0                          # (15)

acceleration = sp.Symbol(r"\ddot x_p", real=True)
hydraulic_force = mass * acceleration + sym["F_r"] + sym["F_ext"]              # Newton (17)
e, de, dde = (sym["x_p"] - sym["x_d"], sym["v_p"] - sym["dx_d"], acceleration - sym["ddx_d"])
residual_18 = (sp.nsimplify(mass) * dde + sym["kv"] * de + sym["kp"] * e
               - (hydraulic_force - force_reference))
assert sp.simplify(sp.nsimplify(residual_18)) == 0                              # (18)

# %% [markdown]
# ## Outer loop alone: rule (19) and erratum (20)
#
# (18) has the characteristic polynomial $m_k s^2 + k_v s + k_p$. The rule
# (19), $k_p = \omega_0^2 m_k$, $k_v = 2\omega_0 m_k$, makes it
# $m_k (s + \omega_0)^2$: a double pole at $-\omega_0$, damping $\zeta = 1$.
# In the standard form that is $s^2 + 2\zeta\omega_0 s + \omega_0^2$; the
# print's (20) has $\zeta\omega_0 s$, which for $\zeta = 1$ would mean a
# damping of 0.5 (**erratum (20)**).
#
# The paper's gains correspond to $\omega_0 = \sqrt{k_p/m_k}$ and a damping
# slightly above one:

# %%
omega_paper, zeta_paper = outer_loop_damping(kp_paper, kv_paper, mass)
kp_rule, kv_rule = gains_from_bandwidth(omega_paper, mass)
display(Markdown(
    rf"paper: $k_p$ = {kp_paper:g} N/m, $k_v$ = {kv_paper:g} N s/m → "
    rf"$\omega_0$ = {omega_paper:.1f} rad/s, $\zeta$ = {zeta_paper:.3f}; "
    rf"rule (19) at that $\omega_0$: $k_v$ = {kv_rule:.1f} N s/m."))

rule_poles = np.roots([mass, kv_rule, kp_rule])
assert np.allclose(rule_poles, -omega_paper, rtol=1e-6)     # double root: sqrt(eps) spread
printed_20 = control.tf([omega_paper ** 2], [1, 1.0 * omega_paper, omega_paper ** 2])
_, zeta_printed, _ = control.damp(printed_20, doprint=False)
assert np.allclose(zeta_printed, 0.5)                        # erratum (20): not zeta = 1
if PAPER:
    assert abs(zeta_paper - 1) < 0.1                         # paper's gains: near critical

# %% [markdown]
# ## The full cascade: inner lag and outer loop together
#
# With the inner loop (15) in place of $F_L = F_{L,d}$, the linearised cascade
# (perturbations compensated) has the characteristic polynomial
#
# $$ m_k s^3 + m_k k_0 s^2 + k_0 k_v s + k_0 k_p $$
#
# (`cascade_characteristic_polynomial`; `cascade_closed_loop` builds the
# transfer function $x_{p,d} \to x_p$ from the blocks). Poles and damping:

# %%
def pole_table(label, k0_value, kp_value, kv_value):
    loop = cascade_closed_loop(k0_value, kp_value, kv_value, mass)
    wn, zeta, poles = control.damp(loop, doprint=False)
    expected = np.roots(cascade_characteristic_polynomial(k0_value, kp_value, kv_value, mass))
    assert np.allclose(np.sort_complex(poles), np.sort_complex(expected), rtol=1e-8)
    return [f"| {label} | {k0_value:g} | {p.real:.1f} {p.imag:+.1f}j | {w:.1f} | {z:.3f} |"
            for p, w, z in zip(poles, wn, zeta, strict=True)], zeta.min()


k0_rule_sweep = [k0_paper, 4 * omega_paper, 8 * omega_paper]
rows = ["| gains | $k_0$ [1/s] | pole [1/s] | $\\omega_n$ [rad/s] | $\\zeta$ |",
        "|---|---|---|---|---|"]
paper_rows, zeta_min_paper = pole_table("paper", k0_paper, kp_paper, kv_paper)
rows += paper_rows
for k0_value in k0_rule_sweep:
    rule_rows, _ = pole_table(f"rule (19), $k_0$ = {k0_value / omega_paper:.2g} $\\omega_0$",
                              k0_value, kp_rule, kv_rule)
    rows += rule_rows
display(Markdown("\n".join(rows)))

# %% [markdown]
# ### The same poles from the nonlinear machine loop
#
# The linear analysis assumes the law (11) linearises the force exactly. The
# check: close the *symbolic* loop (plant + (11) + (14) + (16), all design
# functions) and linearise it by CasADi at its equilibrium at mid-stroke
# (`design.analysis.cascade_report.closed_loop_linearization`). Three of its four
# eigenvalues must be the python-control poles; the fourth, near zero, is the
# pressure-level internal dynamics that (11) renders unobservable.

# %%
x_eq, u_eq, eigenvalues = closed_loop_linearization(design, 0.5 * params.stroke)
cascade = np.sort_complex(control.poles(cascade_closed_loop(k0_paper, kp_paper, kv_paper, mass)))
internal, matched = eigenvalues[0], np.sort_complex(eigenvalues[1:])
display(Markdown(f"CasADi Jacobian eigenvalues: {np.array2string(eigenvalues, precision=4)} 1/s; "
                 f"internal dynamics {internal.real:.4f} 1/s"))
# Jacobian by AD at an equilibrium found in closed form: agreement to round-off
# of a 4x4 eigenproblem with entries up to ~1e13 (kappa), hence 1e-6 relative
assert np.all(np.abs(matched - cascade) < 1e-6 * np.abs(cascade))
assert abs(internal) < 0.01 * np.abs(cascade).min()

# %% [markdown]
# The paper's $k_0 = 125$ 1/s is *below* its own $\omega_0 \approx 136$ rad/s:
# the force loop is slower than the position loop it serves. The cascade is
# then far from the designed double pole: a lightly damped pair appears.

# %%
if PAPER:
    assert k0_paper < omega_paper
    assert zeta_min_paper < 0.3

# %% [markdown]
# ## Root locus over $k_0$
#
# Dividing the characteristic polynomial by $m_k s^3$ gives
# $1 + k_0\,\frac{m_k s^2 + k_v s + k_p}{m_k s^3} = 0$: a root locus in $k_0$
# with three poles at the origin and the zeros of the outer loop (the double
# zero at $-\omega_0$ under rule (19)). Routh–Hurwitz on the cubic gives
# stability iff $m_k k_0 \cdot k_0 k_v > m_k \cdot k_0 k_p$, i.e.
# $k_0 > k_p / k_v$ ($= \omega_0/2$ under rule (19)), and at that gain the
# locus crosses the imaginary axis at $\pm j\sqrt{k_p/m_k} = \pm j\omega_0$.

# %%
s = control.tf("s")
loop_in_k0 = {
    "paper": (mass * s ** 2 + kv_paper * s + kp_paper) / (mass * s ** 3),
    "rule (19)": (mass * s ** 2 + kv_rule * s + kp_rule) / (mass * s ** 3),
}
gains = np.concatenate([np.geomspace(1.0, 1e4, 400), [k0_paper, kp_paper / kv_paper]])
gains.sort()
fig, ax = plt.subplots(figsize=(6.5, 5))
for (label, loop), color in zip(loop_in_k0.items(), ("C0", "C1"), strict=True):
    loci = control.root_locus_map(loop, gains=gains).loci
    ax.plot(loci.real / omega_paper, loci.imag / omega_paper, ".", ms=1.5, color=color)
    ax.plot([], [], ".", color=color, label=label)
for k0_value, marker, label in ((k0_paper, "o", "paper $k_0$"),
                                (4 * omega_paper, "s", r"$k_0 = 4\omega_0$")):
    kv_used, kp_used = (kv_paper, kp_paper) if marker == "o" else (kv_rule, kp_rule)
    marked = np.roots(cascade_characteristic_polynomial(k0_value, kp_used, kv_used, mass))
    ax.plot(marked.real / omega_paper, marked.imag / omega_paper, marker, mfc="none", ms=9,
            color="k", label=label)
ax.axvline(0, color="k", lw=0.6)
ax.set_xlim(-6, 1)
ax.set_ylim(-2.5, 2.5)
ax.set_xlabel(r"real part / $\omega_0$ [–]  ($\omega_0$ = %.1f rad/s)" % omega_paper)
ax.set_ylabel(r"imaginary part / $\omega_0$ [–]")
ax.set_title("closed-loop poles of the cascade as $k_0$ goes from 1 to $10^4$ 1/s", fontsize=9)
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8)
plt.show()

for kp_value, kv_value in ((kp_paper, kv_paper), (kp_rule, kv_rule)):
    k0_critical = kp_value / kv_value
    at_boundary = np.roots(cascade_characteristic_polynomial(k0_critical, kp_value, kv_value, mass))
    crossing = at_boundary[np.argmax(at_boundary.imag)]
    # the roots of a cubic are accurate to ~1e-12 relative; 1e-9 leaves margin
    assert abs(crossing.real) < 1e-9 * abs(crossing)
    assert abs(crossing.imag / np.sqrt(kp_value / mass) - 1) < 1e-9
    slightly_less = np.roots(cascade_characteristic_polynomial(0.99 * k0_critical, kp_value,
                                                                kv_value, mass))
    assert slightly_less.real.max() > 0                      # unstable below k_p / k_v

# %% [markdown]
# ## How large must $k_0$ be? Damping against $k_0/\omega_0$
#
# Under rule (19) the cubic scales with $\omega_0$: with $s = \omega_0\lambda$
# and $r = k_0/\omega_0$ it is $\lambda^3 + r\lambda^2 + 2r\lambda + r$, so
# the damping depends on the ratio $r$ only. The plot shows the smallest
# damping of the three poles and the slowest pole against $r$.

# %%
ratios = np.geomspace(0.5, 20, 300)
zeta_min, slowest = [], []
for ratio in ratios:
    poles = np.roots(cascade_characteristic_polynomial(ratio * omega_paper, kp_rule, kv_rule, mass))
    zeta_min.append(np.min(-poles.real / np.abs(poles)))
    slowest.append(np.min(np.abs(poles.real)) / omega_paper)
zeta_min, slowest = np.array(zeta_min), np.array(slowest)
ratio_for_07 = ratios[np.argmax(zeta_min >= 0.7)]
ratio_all_real = ratios[np.argmax(zeta_min >= 1 - 1e-9)]

fig, ax = plt.subplots(figsize=(6.5, 4))
ax.semilogx(ratios, zeta_min, label="smallest damping $\\zeta$")
ax.semilogx(ratios, slowest, label=r"slowest pole $|\mathrm{Re}\,s|/\omega_0$")
ax.axvline(k0_paper / omega_paper, color="k", ls=":", label="paper's $k_0/\\omega_0$")
ax.axvline(ratio_for_07, color="C2", ls="--", label=f"$\\zeta = 0.7$ at {ratio_for_07:.1f}")
ax.set_xlabel(r"$k_0 / \omega_0$ [–]")
ax.set_ylabel("damping / normalised pole [–]")
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=8)
plt.show()
display(Markdown(
    rf"$\zeta \geq 0.7$ needs $k_0 \geq {ratio_for_07:.1f}\,\omega_0$; all poles real from "
    rf"$k_0 \approx {ratio_all_real:.1f}\,\omega_0$; the paper has "
    rf"$k_0 = {k0_paper / omega_paper:.2f}\,\omega_0$."))
assert 3.5 < ratio_for_07 < 4.5 and 6 < ratio_all_real < 8   # the "about 4" and "about 7" below

# %% [markdown]
# ## The sample time bounds $k_0$ from above
#
# On the PLC, $v$ is held over each sample $\tau$ and $\dot F_L = v$ exactly
# (law (11)), so the sampled inner loop is
# $F_{L,k+1} = F_{L,k} + \tau k_0 (F_{L,d} - F_{L,k})$: one pole at
# $z = 1 - k_0\tau$, monotone for $k_0\tau < 1$, unstable beyond 2. Checked
# with python-control's zero-order-hold discretisation of the integrator:

# %%
integrator = control.c2d(1 / s, params.sample_time, method="zoh")
for k0_value in (k0_paper, 0.5 / params.sample_time, 1.5 / params.sample_time):
    inner_discrete = control.feedback(k0_value * integrator, 1)
    pole = control.poles(inner_discrete)[0]
    assert abs(pole - (1 - k0_value * params.sample_time)) < 1e-12      # exact ZOH
display(Markdown(rf"$1/\tau$ = {1 / params.sample_time:g} 1/s, so $\omega_0 \lesssim "
                 rf"1/({ratio_for_07:.1f}\,\tau) \approx {1 / (ratio_for_07 * params.sample_time):.0f}$"
                 " rad/s keeps both the damping and the sampled inner loop well behaved."))

# %% [markdown]
# ## Step and Bode plots, $x_{p,d} \to x_p$
#
# `cascade_closed_loop` includes the feed-forward of (16) ($m_k\ddot x_{p,d}$,
# $k_v\dot x_{p,d}$): with an ideal inner loop $x_p$ would follow $x_{p,d}$
# exactly; the lag (15) is what is left. A step reference is the harshest
# test of that lag (the feed-forward of a step is an impulse the lag filters).

# %%
cases = {
    f"paper ($k_0$ = {k0_paper:g})": (k0_paper, kp_paper, kv_paper),
    r"rule (19), $k_0 = 4\omega_0$": (4 * omega_paper, kp_rule, kv_rule),
    r"rule (19), $k_0 = 8\omega_0$": (8 * omega_paper, kp_rule, kv_rule),
}
time = np.linspace(0, 0.15, 1501)
omega = np.logspace(0, 4, 400)
fig, (ax_step, ax_mag, ax_phase) = plt.subplots(3, 1, figsize=(7, 9))
for label, (k0_value, kp_value, kv_value) in cases.items():
    loop = cascade_closed_loop(k0_value, kp_value, kv_value, mass)
    response = control.step_response(loop, T=time)
    ax_step.plot(response.time, response.outputs, label=label)
    freq = control.frequency_response(loop, omega)
    ax_mag.semilogx(omega, 20 * np.log10(freq.magnitude), label=label)
    ax_phase.semilogx(omega, np.degrees(np.unwrap(freq.phase)), label=label)
    assert abs(control.dcgain(loop) - 1) < 1e-9                 # no steady-state error (round-off)
ax_step.set_xlabel("time $t$ [s]")
ax_step.set_ylabel("$x_p$ / step height of $x_{p,d}$ [–]")
ax_mag.set_ylabel("magnitude $|x_p / x_{p,d}|$ [dB]")
ax_phase.set_ylabel("phase [deg]")
ax_phase.set_xlabel(r"angular frequency $\omega$ [rad/s]")
for ax in (ax_step, ax_mag, ax_phase):
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Load stiffness without load compensation
#
# If the load is *not* fed forward ($F_\mathrm{ext}$ dropped from (16)), it
# enters the same blocks as a force at the mass. From the block diagram of
# `cascade_closed_loop` (lag, mass, PD) the compliance is
#
# $$ \frac{x_p}{F_\mathrm{ext}} = -\frac{s + k_0}{m_k s^3 + m_k k_0 s^2 + k_0 k_v s + k_0 k_p}, $$
#
# whose static value is $-1/k_p$: with the paper's $k_p$ a load of 500 N
# moves the piston by ~45 mm. This is the lost "load stiffness" of Fig. 6b;
# the observer of notebook 4 restores it by estimating $F_\mathrm{ext}$.

# %%
inner = k0_paper / (s + k0_paper)
mass_block = 1 / (mass * s ** 2)
pd = kv_paper * s + kp_paper
compliance = control.minreal(-mass_block / (1 + mass_block * inner * pd), verbose=False)
denominator = np.array(compliance.den[0][0]) / compliance.den[0][0][0]
expected = cascade_characteristic_polynomial(k0_paper, kp_paper, kv_paper, mass)
assert np.allclose(denominator, expected / expected[0], rtol=1e-9)   # same cascade
assert abs(control.dcgain(compliance) * kp_paper + 1) < 1e-9          # static -1/k_p
freq = control.frequency_response(compliance, omega)
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.loglog(omega, freq.magnitude * 1e3 * 100, label="paper's gains, no load compensation")
ax.set_xlabel(r"angular frequency $\omega$ [rad/s]")
ax.set_ylabel("deflection per 100 N load [mm]")
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=8)
plt.show()
display(Markdown(f"static deflection under 500 N: {500 / kp_paper * 1e3:.1f} mm"))

# %% [markdown]
# ## What the analysis suggests
#
# * The rule (19) places the outer-loop poles as designed only if the force
#   loop is much faster: $k_0 \gtrsim 4\,\omega_0$ keeps every pole of the
#   cascade at $\zeta \ge 0.7$, and from about $7\,\omega_0$ all poles are real.
# * Stability alone requires $k_0 > k_p/k_v$ ($= \omega_0/2$ under rule (19)).
# * The PLC's sample time caps $k_0$ below $1/\tau$ = 1000 1/s (monotone
#   sampled force loop), so with $\tau$ = 1 ms an $\omega_0$ up to about
#   $1/(4\tau) \approx 250$ rad/s (less, with margin) is consistent with both.
# * The paper's pair $k_0 = 125$ 1/s, $\omega_0 \approx 136$ rad/s violates the
#   first point ($k_0/\omega_0 \approx 0.9$) and gives a cascade pair with
#   $\zeta \approx 0.15$; either $k_0 \approx 550$ 1/s for that $\omega_0$,
#   or $\omega_0 \approx k_0/4 \approx 30$ rad/s for that $k_0$, would match
#   the design intent. The parameter file keeps the paper's gains as printed.
