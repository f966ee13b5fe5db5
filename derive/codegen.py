"""Lowering of the derived equations to a readable JAX module (``harpy_jax/structure/_generated.py``).

Common subexpressions are eliminated with ``sympy.cse`` per generated function (the sines and cosines
of ψ, tilt, cone and of the tower-top/shaft rotations are computed once each). Integrals arrive as
arrays (ModalIntegrals.mass[k, l] = ∫ m B_k B_l dz, aero[c, k] = ∫ f_c B_k dz) and are unpacked
into named locals at the top of each function, so the code reads like the thesis's formulas.
"""

from __future__ import annotations

import math

import sympy as sp
from sympy.printing.numpy import JaxPrinter

from .fastgen import fast_code
from .model import (
    PARAMS,
    _TOWER_SHORT,
    Derived,
    basis_names,
    exact_kinematics,
    force_integral_name,
    mass_integral_name,
)

# ring constant name -> expression on the StructuralParams object `params`
PARAM_SOURCE = {
    "s_tilt": "jnp.sin(params.tilt)", "c_tilt": "jnp.cos(params.tilt)",
    "s_cone": "jnp.sin(params.cone)", "c_cone": "jnp.cos(params.cone)",
    "s_l": "params.shaft_length", "h_t": "params.tower_height", "g": "params.gravity",
    "m_n": "params.nacelle_mass", "m_h": "params.hub_mass",
    "I_tx": "params.nacelle_inertia_tilt", "I_tz": "params.nacelle_inertia_yaw", "I_h": "params.hub_inertia",
    "k_tx": "params.k_tx", "k_ty": "params.k_ty", "g_tx": "params.g_tx", "g_tz": "params.g_tz",
    "g_sy": "params.g_sy",
}
assert set(PARAM_SOURCE) == set(PARAMS)


class _Printer(JaxPrinter):
    def _print_Rational(self, expr):  # 1/2 -> 0.5 (exact in binary for the halves we meet)
        return repr(float(expr)) if expr.q in (1, 2, 4, 8) else f"({expr.p}/{expr.q})"


_PR = _Printer({"fully_qualified_modules": True})


def _code(e) -> str:
    return _PR.doprint(e).replace("jax.numpy.", "jnp.")


def _matrix_code(M: sp.Matrix) -> str:
    if M.rows == 0 or M.cols == 0:
        return f"jnp.zeros(({M.rows}, {M.cols}), dtype=_dtype())"
    rows = ["[" + ", ".join(_code(M[i, j]) for j in range(M.cols)) + "]" for i in range(M.rows)]
    return "_mat([" + ",\n        ".join(rows) + "])"


def _vector_code(v: sp.Matrix) -> str:
    if len(v) == 0:
        return "jnp.zeros((0,), dtype=_dtype())"
    return "_vec([" + ", ".join(_code(x) for x in v) + "])"


def _cse_head(name, args, doc, unpack, flat):
    """The head of a generated function: ``def`` line, docstring, the unpack lines whose variable
    the expressions use, and the CSE temporaries of ``flat``. Returns (lines, reduced exprs)."""
    reps, red = sp.cse(flat, symbols=sp.numbered_symbols("x"), optimizations=None, order="none")
    used = set()
    for _, e in reps:
        used |= {str(s) for s in e.free_symbols}
    for e in red:
        used |= {str(s) for s in e.free_symbols}
    lines = [f"def {name}({', '.join(args)}):", f'    """{doc}"""']
    for var, src in unpack:
        if var in used and var != src:
            lines.append(f"    {var} = {src}")
    for sym, e in reps:
        lines.append(f"    {sym} = {_code(e)}")
    return lines, red


def _function(name, args, doc, unpack, outputs: dict[str, sp.Matrix], vector_outputs=()):
    """One generated function: unpack lines, CSE temporaries, outputs."""
    mats = list(outputs.values())
    lines, red = _cse_head(name, args, doc, unpack, [e for M in mats for e in M])
    pos = 0
    names = []
    for key, M in outputs.items():
        k = len(M)
        part = sp.Matrix(M.rows, M.cols, red[pos:pos + k]) if k else sp.zeros(M.rows, M.cols)
        pos += k
        code = _vector_code(part) if key in vector_outputs else _matrix_code(part)
        lines.append(f"    {key} = {code}")
        names.append(key)
    lines.append(f"    return {', '.join(names)}")
    return "\n".join(lines) + "\n"


def _sorted_monomials(monos):
    return sorted(monos, key=lambda m: (sum(m), tuple(-e for e in m)))


def _linear_split(exprs, state):
    """Write each of ``exprs`` as Σ_f feature_f(state) · coefficient_f,i (constants).

    Returns (monomials: list of exponent tuples over ``state``, {(f, i): coefficient expr})."""
    terms = {}
    for i, e in enumerate(exprs):
        if e == 0:
            continue
        for mon, coef in sp.Poly(sp.expand(e), *state).terms():
            terms[(mon, i)] = coef
    monos = _sorted_monomials({m for m, _ in terms})
    if any(k > 2 for m in monos for k in m):
        raise AssertionError("feature monomials of degree > 2 in one variable (see _monomials)")
    index = {m: f for f, m in enumerate(monos)}
    bad = set(state)
    for (m, i), coef in terms.items():
        if coef.free_symbols & bad:
            raise AssertionError("coefficient depends on the state")
    return monos, {(index[m], i): coef for (m, i), coef in terms.items()}


def _monomial_code(state, mon):
    e = sp.Mul(*[s**k for s, k in zip(state, mon)])
    return repr(1.0) if e == 1 else _code(e)


def _sparse_function(name, args, doc, unpack, arrays):
    """A generated function returning dense arrays assembled from their nonzero entries.

    arrays: {name: (shape, {index tuple: expr})}."""
    keys = {k: sorted(v[1]) for k, v in arrays.items()}
    lines, red = _cse_head(name, args, doc, unpack, [arrays[k][1][ix] for k in arrays for ix in keys[k]])
    pos = 0
    for k, (shape, _) in arrays.items():
        ix = keys[k]
        vals = red[pos:pos + len(ix)]
        pos += len(ix)
        if not ix:
            lines.append(f"    {k} = jnp.zeros({shape!r}, dtype=_dtype())")
            continue
        idx = ", ".join("(" + ", ".join(str(t[d]) for t in ix) + ",)" for d in range(len(shape)))
        lines.append(f"    {k} = jnp.zeros({shape!r}, dtype=_dtype()).at[{idx}].set(_vec([")
        for j in range(0, len(vals), 4):
            lines.append("        " + ", ".join(_code(v) for v in vals[j:j + 4]) + ",")
        lines.append("    ]))")
    lines.append(f"    return {', '.join(arrays)}")
    return "\n".join(lines) + "\n"


def _feature_function(name, args, doc, unpack, state, monos):
    lines = [f"def {name}({', '.join(args)}):", f'    """{doc}"""']
    used = {str(s) for m in monos for s, k in zip(state, m) if k}
    for var, src in unpack:
        if var in used and var != src:
            lines.append(f"    {var} = {src}")
    items = [_monomial_code(state, m) for m in monos]
    lines.append("    return _vec([")
    for j in range(0, len(items), 6):
        lines.append("        " + ", ".join(items[j:j + 6]) + ",")
    lines.append("    ])")
    return "\n".join(lines) + "\n"


def _fast_path(der):
    """Coefficient/feature form of the blade and tower blocks (see module docstring of codegen)."""
    o = der.options
    n, nt = o.n_modes, len(o.tower_dofs)
    S = der.symbols
    basis = basis_names(n)
    b = der.blade
    struct_state = [S["s_psi"], S["c_psi"], S["Om"], S["Omd"]]
    aero_syms = [S[force_integral_name(c, k)] for c in "xyz" for k in basis]
    q_syms = [S[f"qb{i}"] for i in range(n)] + [S[_TOWER_SHORT[d]] for d in o.tower_dofs]
    aero_state = [S["s_psi"], S["c_psi"]] + q_syms
    keys = [f"{m}_{blk}" for m in "MCK" for blk in ("bb", "bt", "tb", "tt")]
    struct_exprs = [e for k in keys for e in b[k]]
    f_exprs = list(b["F_b"]) + list(b["F_t"])
    f0, fa = [], {}
    for j, e in enumerate(f_exprs):
        e = sp.expand(e)
        P = sp.Poly(e, *aero_syms) if e != 0 else None
        rest = sp.S.Zero
        if P is not None:
            for mon, coef in P.terms():
                if sum(mon) == 0:
                    rest += coef
                else:
                    fa[(j, mon.index(1))] = coef
        f0.append(rest)
    monos, coef = _linear_split(struct_exprs + f0, struct_state)
    n_out = len(struct_exprs) + len(f0)
    a_terms = {}
    for (j, a), e in fa.items():
        for mon, cf in sp.Poly(e, *aero_state).terms():
            a_terms[(j, a, mon)] = cf
    a_monos = _sorted_monomials({m for (_, _, m) in a_terms})
    if any(k > 2 for m in a_monos for k in m):
        raise AssertionError("aero feature monomials of degree > 2 in one variable")
    a_index = {m: f for f, m in enumerate(a_monos)}
    for cf in a_terms.values():
        if cf.free_symbols & set(aero_state + struct_state + aero_syms):
            raise AssertionError("aerodynamic coefficient depends on the state")
    a_coef = {(j, a, a_index[m]): cf for (j, a, m), cf in a_terms.items()}
    layout = []  # (name, shape) of the blocks in the structural output vector
    for k in keys:
        layout.append((k, tuple(b[k].shape)))
    layout += [("F_b", (n,)), ("F_t", (nt,))]
    tw = der.tower
    t_state = [S["Om"], S["Omd"]]
    t_keys = ["M", "C", "K"]
    t_exprs = [e for k in t_keys for e in tw[k]] + list(tw["F"])
    t_monos, t_coef = _linear_split(t_exprs, t_state)
    return dict(struct_state=struct_state, monos=monos, coef=coef, n_out=n_out, aero_state=aero_state,
                a_monos=a_monos, a_coef=a_coef, n_f=n + nt, n_aero=len(aero_syms), layout=layout,
                t_state=t_state, t_monos=t_monos, t_coef=t_coef, t_out=len(t_exprs))


def _constant_symbols(der):
    """The time-invariant symbols, in the order of _constant_vector (index 0 is the number 1)."""
    S = der.symbols
    n = der.options.n_modes
    basis = basis_names(n)
    names = list(PARAMS) + [mass_integral_name(a, basis[j]) for i, a in enumerate(basis) for j in range(i, len(basis))]
    names += [f"w{i}" for i in range(n)] + [f"G_{i}_{j}" for i in range(n) for j in range(i, n)]
    return names, [S[nm] for nm in names]


def _term_tables(arrays, const_syms):
    """Expand every coefficient into Σ r Π constants: (out index, r, factor indices) tables for
    arrays {name: (shape, {index: expr})}, flattened one after the other."""
    outs, coefs, facts, offsets = [], [], [], {}
    pos = 0
    for name, (shape, entries) in arrays.items():
        offsets[name] = (pos, shape)
        strides = [math.prod(shape[d + 1:]) for d in range(len(shape))]
        for ix in sorted(entries):
            e = entries[ix]
            flat = pos + sum(i * st for i, st in zip(ix, strides))
            for mon, r in sp.Poly(e, *const_syms).terms():
                outs.append(flat)
                coefs.append(float(r))
                facts.append([k + 1 for k, m in enumerate(mon) for _ in range(m)])
        pos += math.prod(shape)
    depth = max((len(f) for f in facts), default=1)
    facts = [f + [0] * (depth - len(f)) for f in facts]
    return outs, coefs, facts, offsets, pos


def _tuple_lines(items, per_line, indent="    "):
    out = []
    for j in range(0, len(items), per_line):
        out.append(indent + ", ".join(items[j:j + per_line]) + ",")
    return "\n".join(out)


def _coefficient_code(der, fp):
    """Tables and the function that evaluates the time-invariant coefficient arrays."""
    names, syms = _constant_symbols(der)
    nt = len(der.options.tower_dofs)
    arrays = {
        "A_blade": ((len(fp["monos"]), fp["n_out"]), fp["coef"]),
        "A_aero": ((fp["n_f"], fp["n_aero"], len(fp["a_monos"])), fp["a_coef"]),
        "A_tower": ((len(fp["t_monos"]), fp["t_out"]), fp["t_coef"]),
    }
    del nt
    outs, coefs, facts, offsets, total = _term_tables(arrays, syms)
    n = der.options.n_modes
    nbas = len(basis_names(n))
    lines = [
        "# Time-invariant coefficients, expanded into terms: coefficient_array.flat[OUT] += COEF * Π v[FACTORS],",
        "# v = _constant_vector(...) (v[0] = 1, then CONSTANTS). The same formulas, factored and readable, are",
        "# _blade_blocks / _tower_blocks below.",
        "CONSTANTS = (",
        _tuple_lines([repr(x) for x in names], 8),
        ")",
        "_TERM_OUT = (",
        _tuple_lines([str(x) for x in outs], 16),
        ")",
        "_TERM_COEF = (",
        _tuple_lines([repr(x) for x in coefs], 8),
        ")",
        "_TERM_FACTORS = (",
        _tuple_lines(["(" + ", ".join(str(i) for i in f) + ")" for f in facts], 6),
        ")",
        "",
        "",
        "def _constant_vector(c, mass, geometric, omega_modes):",
        '    """[1, CONSTANTS...] from the StructuralParams constants and ModalIntegrals arrays."""',
        f"    iu = jnp.triu_indices({nbas})",
        f"    ig = jnp.triu_indices({n})",
        "    return jnp.concatenate([jnp.ones((1,), dtype=_dtype()), jnp.stack([c[p] for p in CONSTANTS[:"
        f"{len(PARAMS)}]]).astype(_dtype()),",
        "                            mass[iu], omega_modes, geometric[ig]])",
        "",
        "",
        "def _coefficient_arrays(c, mass, geometric, omega_modes):",
        '    """A_blade (feature, output): one blade\'s blocks = monomials(BLADE_FEATURES) @ A_blade (layout',
        "    BLADE_LAYOUT); A_aero (F row, aero integral, aero feature): F_aero[j] = Σ aero[a] A_aero[j, a, f]",
        '    monomials(AERO_FEATURES)[f]; A_tower (feature, output), layout TOWER_LAYOUT."""',
        "    v = _constant_vector(c, mass, geometric, omega_modes)",
        "    terms = jnp.asarray(_TERM_COEF, dtype=_dtype()) * jnp.prod(v[jnp.asarray(_TERM_FACTORS)], axis=1)",
        f"    flat = jnp.zeros(({total},), dtype=_dtype()).at[jnp.asarray(_TERM_OUT)].add(terms)",
    ]
    for name, (start, shape) in offsets.items():
        size = math.prod(shape)
        lines.append(f"    {name} = flat[{start}:{start + size}].reshape({shape!r})")
    lines.append("    return " + ", ".join(offsets))
    return "\n".join(lines) + "\n"


def _unpack_common(opts, *, blade=True, tower=True, rates=True):
    n = opts.n_modes
    out = []
    if blade:
        out += [(f"qb{i}", f"qb[{i}]") for i in range(n)]
    if tower:
        for k, d in enumerate(opts.tower_dofs):
            out.append((_TOWER_SHORT[d], f"qt[{k}]"))
    if rates:
        if blade:
            out += [(f"d_qb{i}", f"qdb[{i}]") for i in range(n)]
        if tower:
            for k, d in enumerate(opts.tower_dofs):
                out.append(("d_" + _TOWER_SHORT[d], f"qdt[{k}]"))
    return out


def generate(der: Derived, command: str) -> str:
    """Source text of the generated module."""
    o = der.options
    n = o.n_modes
    basis = basis_names(n)
    nbas = len(basis)

    # --- per-blade blocks
    unpack = _unpack_common(o, rates=False)
    unpack += [("Om", "omega"), ("Omd", "omega_dot"), ("s_psi", "s_psi"), ("c_psi", "c_psi")]
    unpack += [(p, f"c['{p}']") for p in PARAMS]
    for i, a in enumerate(basis):
        for j in range(i, nbas):
            unpack.append((mass_integral_name(a, basis[j]), f"mass[{i}, {j}]"))
    for ci, c in enumerate("xyz"):
        for k, b in enumerate(basis):
            unpack.append((force_integral_name(c, b), f"aero[{ci}, {k}]"))
    unpack += [(f"w{i}", f"omega_modes[{i}]") for i in range(n)]
    unpack += [(f"G_{i}_{j}", f"geometric[{i}, {j}]") for i in range(n) for j in range(i, n)]
    b = der.blade
    blade_fn = _function(
        "_blade_blocks",
        ["qb", "qt", "omega", "omega_dot", "s_psi", "c_psi", "c", "mass", "geometric", "omega_modes", "aero"],
        "Contributions of one blade (sin/cos of its azimuth ψ_b = θ + η_b given) to M, C, K, F:\n"
        "    blade-blade (n, n), blade-tower (n, nt), tower-blade (nt, n), tower-tower (nt, nt) blocks and\n"
        "    the blade (n,) and tower (nt,) parts of F. F includes the aerodynamic generalised forces to\n"
        "    first order in q.",
        unpack,
        {"M_bb": b["M_bb"], "M_bt": b["M_bt"], "M_tb": b["M_tb"], "M_tt": b["M_tt"],
         "C_bb": b["C_bb"], "C_bt": b["C_bt"], "C_tb": b["C_tb"], "C_tt": b["C_tt"],
         "K_bb": b["K_bb"], "K_bt": b["K_bt"], "K_tb": b["K_tb"], "K_tt": b["K_tt"],
         "F_b": b["F_b"], "F_t": b["F_t"]},
        vector_outputs=("F_b", "F_t"),
    )
    tw = der.tower
    tower_unpack = _unpack_common(o, blade=False, rates=False)
    tower_unpack += [("Om", "omega"), ("Omd", "omega_dot")] + [(p, f"c['{p}']") for p in PARAMS]
    tower_fn = _function(
        "_tower_blocks", ["qt", "omega", "omega_dot", "c"],
        "Nacelle, hub and tower-top/shaft springs: M, C, K (nt, nt) and F (nt,).",
        tower_unpack, {"M_t": tw["M"], "C_t": tw["C"], "K_t": tw["K"], "F_t": tw["F"]},
        vector_outputs=("F_t",),
    )

    # --- exact kinematics
    kin = exact_kinematics(o)
    kin_unpack = _unpack_common(o)
    kin_unpack += [("psi", "psi"), ("Om", "omega"), ("tilt", "params.tilt"), ("cone", "params.cone"),
                   ("s_l", "params.shaft_length"), ("h_t", "params.tower_height"),
                   ("x0", "x0"), ("y0", "y0"), ("z", "z")]
    kin_unpack += [(f"phix{i}", f"phix[{i}]") for i in range(n)] + [(f"phiy{i}", f"phiy[{i}]") for i in range(n)]
    frames_fn = _function(
        "frame_tensors_blade", ["qt", "psi", "params"],
        "Transformation tensors A01, A12, A23, A34 (thesis 2.23–2.26) for one blade, ψ = θ + η_b\n"
        "    (A23 turns by ψ + θ_sy). Exact trigonometry. A_ij maps frame-i components to frame j.",
        [x for x in kin_unpack if x[0] in ("psi", "tilt", "cone")] + _unpack_common(o, blade=False, rates=False),
        {"A01": kin["A01"], "A12": kin["A12"], "A23": kin["A23"], "A34": kin["A34"]},
    )
    sec_fn = _function(
        "section_kinematics", ["qb", "qt", "qdb", "qdt", "omega", "psi", "params", "x0", "y0", "z", "phix", "phiy"],
        "Position in frame 0 (2.19) and absolute velocity in frame 4 (2.27) of one blade section.\n"
        "    x0, y0, z: undeformed section position in frame 4 (z from the rotor centre) [m]; phix, phiy:\n"
        "    (n_modes,) mode shapes at the section. Exact trigonometry. Returns (r0 (3,), v4 (3,)).",
        kin_unpack, {"r0": kin["r0"], "v4": kin["v4"]}, vector_outputs=("r0", "v4"),
    )

    names = ", ".join(f'"{d}"' for d in o.tower_dofs)
    header = f'''"""Structural equations of motion of the turbine, GENERATED by ``derive`` — do not edit.

Made by ``{command}`` from the SymPy derivation in ``derive/`` (see derive/README.md); the test
``tests/test_derive.py`` checks that this file is what the derivation gives (``python -m derive
--check``).

Options: n_modes={n}, tower DOFs=({names}), stiffening={o.stiffening}, tilt={o.tilt}, cone={o.cone},
gravity={o.gravity}, orthogonal_shapes={o.orthogonal_shapes}, hub_rotation={o.hub_rotation}.

State vector q (and q̇, q̈): [blade 0 modes 0..n-1, blade 1 modes, ..., tower DOFs {names}].
Blade basis functions B_k (order of ModalIntegrals.mass rows/cols and of the aero integrals):
{basis}.
All SI units and radians; frames O0–O4 of the thesis (chapter 2).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jax.scipy.linalg import block_diag

N_MODES = {n}
TOWER_DOFS = ({names}{"," if len(o.tower_dofs) == 1 else ""})
BASIS = {tuple(basis)!r}
STIFFENING = {o.stiffening}


def _dtype():
    return jnp.result_type(float)


def _mat(rows):
    return jnp.array(rows, dtype=_dtype())


def _vec(items):
    return jnp.array(items, dtype=_dtype())


def _constants(params):
    """The constants the generated formulas use, from a StructuralParams."""
    return {{
'''
    header += "".join(f"        '{k}': {v},\n" for k, v in PARAM_SOURCE.items()) + "    }\n\n\n"

    template = '''

def _split(x, n_blades):
    nb = n_blades * N_MODES
    return x[:nb].reshape(n_blades, N_MODES), x[nb:]


def _assemble(bb, bt, tb, tt):
    """Whole-system matrix from per-blade blocks bb (blade, n, n), bt (blade, n, nt),
    tb (blade, nt, n) and the summed tower block tt (nt, nt)."""
    n_blades = bb.shape[0]
    top_left = block_diag(*[bb[i] for i in range(n_blades)])
    if len(TOWER_DOFS) == 0:
        return top_left
    top = jnp.concatenate([top_left, bt.reshape(n_blades * N_MODES, len(TOWER_DOFS))], axis=1)
    bottom = jnp.concatenate([jnp.concatenate([tb[i] for i in range(n_blades)], axis=1), tt], axis=1)
    return jnp.concatenate([top, bottom], axis=0)


@jax.jit
def coefficients(params, integrals):
    """The time-invariant coefficient arrays of the equations (compute once per turbine; inside a
    jitted time loop XLA hoists them when params and integrals are loop-invariant)."""
    c = _constants(params)
    A_blade, A_aero, A_tower = _coefficient_arrays(c, integrals.mass, integrals.geometric, integrals.omega)
    return {"blade": A_blade, "aero": A_aero, "tower": A_tower, "fast": _fast_vector(A_blade, A_aero, A_tower)}


def _monomials(x, exponents):
    """(..., k) values, (feature, k) exponents (≤ 2) -> (..., feature) monomials, in one fused
    elementwise expression (equivalent to _blade_features & co., which document them)."""
    e = jnp.asarray(exponents, dtype=x.dtype)
    e = e.reshape((1,) * (x.ndim - 1) + e.shape)
    xe = x[..., None, :]
    terms = jnp.where(e == 0, 1.0, jnp.where(e == 1, xe, xe * xe))
    return jnp.prod(terms, axis=-1)


def _unflatten(y, layout):
    out, pos = {}, 0
    for name, shape in layout:
        size = math.prod(shape)
        out[name] = y[..., pos:pos + size].reshape(y.shape[:-1] + shape)
        pos += size
    return out


@jax.jit
def system_matrices_from_coefficients(coeffs, q, qd, omega, omega_dot, azimuth, blade_offset, aero=None):
    """As :func:`system_matrices`, from ``coefficients(params, integrals)`` and params.blade_offset.

    Each blade's blocks are (monomials of sin ψ_b, cos ψ_b, Ω, Ω̇) @ (coefficient matrix); the
    aerodynamic part of F is bilinear in the force integrals and (monomials of sin ψ_b, cos ψ_b, q).
    """
    del qd  # the linearised matrices do not depend on q̇
    n_blades = blade_offset.shape[0]
    qb, qt = _split(q, n_blades)
    psi = azimuth + blade_offset
    s_psi, c_psi = jnp.sin(psi), jnp.cos(psi)
    ones = jnp.ones_like(s_psi)
    rotor = jnp.stack([s_psi, c_psi, omega * ones, omega_dot * ones], axis=-1)   # (blade, 4)
    blk = _unflatten(_monomials(rotor, BLADE_FEATURES) @ coeffs["blade"], BLADE_LAYOUT)
    F_b, F_t = blk["F_b"], blk["F_t"]
    if aero is not None:
        x = jnp.concatenate([s_psi[:, None], c_psi[:, None], qb, jnp.broadcast_to(qt, (n_blades, qt.shape[0]))],
                            axis=-1)
        af = _monomials(x, AERO_FEATURES)                                           # (blade, aero feature)
        outer = (aero.reshape(n_blades, -1, 1) * af[:, None, :]).reshape(n_blades, -1)
        fa = outer @ coeffs["aero"].reshape(coeffs["aero"].shape[0], -1).T          # (blade, F row)
        F_b, F_t = F_b + fa[:, :N_MODES], F_t + fa[:, N_MODES:]
    if len(TOWER_DOFS):
        tw = _unflatten(_monomials(jnp.stack([omega, omega_dot])[None, :] * jnp.ones((1, 1)), TOWER_FEATURES)[0]
                        @ coeffs["tower"], TOWER_LAYOUT)
    else:  # no tower DOFs: empty tower blocks
        tw = {name: jnp.zeros(shape, dtype=_dtype()) for name, shape in TOWER_LAYOUT}
    M = _assemble(blk["M_bb"], blk["M_bt"], blk["M_tb"], blk["M_tt"].sum(0) + tw["M"])
    C = _assemble(blk["C_bb"], blk["C_bt"], blk["C_tb"], blk["C_tt"].sum(0) + tw["C"])
    K = _assemble(blk["K_bb"], blk["K_bt"], blk["K_tb"], blk["K_tt"].sum(0) + tw["K"])
    F = jnp.concatenate([F_b.reshape(-1), F_t.sum(0) + tw["F"]])
    return M, C, K, F


@jax.jit
def system_matrices(q, qd, omega, omega_dot, azimuth, params, integrals, aero=None):
    """M, C, K (N, N) and F (N,) of M q̈ + C q̇ + K q = F (thesis 2.82) at one instant.

    Args:
        q, qd: (N,) generalised coordinates and velocities (order: see module docstring).
        omega, omega_dot: rotor speed Ω = θ̇ [rad/s] and acceleration Ω̇ [rad/s²].
        azimuth: rotor azimuth θ [rad] (blade b sits at θ + params.blade_offset[b]).
        params: StructuralParams. integrals: ModalIntegrals.
        aero: (blade, 3, len(BASIS)) force integrals ∫ f4_c B_k dz (harpy_jax.structure.aero_integrals),
            or None for no aerodynamic load.
    """
    return system_matrices_from_coefficients(coefficients(params, integrals), q, qd, omega, omega_dot, azimuth,
                                             params.blade_offset, aero)


def system_matrices_direct(q, qd, omega, omega_dot, azimuth, params, integrals, aero=None):
    """As :func:`system_matrices`, evaluating the derived formulas entry by entry (the readable
    form, ``_blade_blocks``/``_tower_blocks``; slower under XLA). Kept as a cross-check."""
    del qd
    n_blades = params.blade_offset.shape[0]
    c = _constants(params)
    qb, qt = _split(q, n_blades)
    psi = azimuth + params.blade_offset
    if aero is None:
        aero = jnp.zeros((n_blades, 3, len(BASIS)), dtype=_dtype())

    def one_blade(qb_, psi_, aero_):
        return _blade_blocks(qb_, qt, omega, omega_dot, jnp.sin(psi_), jnp.cos(psi_), c,
                             integrals.mass, integrals.geometric, integrals.omega, aero_)

    (M_bb, M_bt, M_tb, M_tt, C_bb, C_bt, C_tb, C_tt, K_bb, K_bt, K_tb, K_tt, F_b, F_t) = jax.vmap(one_blade)(
        qb, psi, aero)
    M_t, C_t, K_t, F_tw = _tower_blocks(qt, omega, omega_dot, c)
    M = _assemble(M_bb, M_bt, M_tb, M_tt.sum(0) + M_t)
    C = _assemble(C_bb, C_bt, C_tb, C_tt.sum(0) + C_t)
    K = _assemble(K_bb, K_bt, K_tb, K_tt.sum(0) + K_t)
    F = jnp.concatenate([F_b.reshape(-1), F_t.sum(0) + F_tw])
    return M, C, K, F


def mass_matrix(q, qd, omega, omega_dot, azimuth, params, integrals):
    """M (N, N) of thesis 2.83."""
    return system_matrices(q, qd, omega, omega_dot, azimuth, params, integrals)[0]


def gyro_matrix(q, qd, omega, omega_dot, azimuth, params, integrals):
    """C (N, N) of thesis 2.84 (gyroscopic / Coriolis terms; no structural damping)."""
    return system_matrices(q, qd, omega, omega_dot, azimuth, params, integrals)[1]


def stiffness_matrix(q, qd, omega, omega_dot, azimuth, params, integrals):
    """K (N, N) of thesis 2.85 (structural: springs, modal stiffness, spin softening, centrifugal
    stiffening, gravity; no aerodynamic terms)."""
    return system_matrices(q, qd, omega, omega_dot, azimuth, params, integrals)[2]


def force_vector(q, qd, omega, omega_dot, azimuth, params, integrals, aero=None):
    """F (N,) of thesis 2.86: gravity, centrifugal, Ω̇ and aerodynamic generalised forces."""
    return system_matrices(q, qd, omega, omega_dot, azimuth, params, integrals, aero)[3]


@jax.jit
def frame_tensors(q, azimuth, params):
    """A01 (3, 3), A12 (3, 3), A23 (blade, 3, 3), A34 (3, 3) at the current state."""
    n_blades = params.blade_offset.shape[0]
    _, qt = _split(q, n_blades)
    psi = azimuth + params.blade_offset
    A01, A12, A23, A34 = jax.vmap(lambda p: frame_tensors_blade(qt, p, params))(psi)
    return A01[0], A12[0], A23, A34[0]


@jax.jit
def section_positions_and_velocities(q, qd, omega, azimuth, params, sections):
    """Each aerodynamic section's position in frame 0 and absolute velocity in frame 4.

    sections: SectionModes (x0, y0, z (sec,), phi_x, phi_y (mode, sec)). Returns r0 and v4, each
    (blade, sec, 3). Vectorised over blades and sections (vmap, no Python loop).
    """
    n_blades = params.blade_offset.shape[0]
    qb, qt = _split(q, n_blades)
    qdb, qdt = _split(qd, n_blades)
    psi = azimuth + params.blade_offset

    def one_section(qb_, qdb_, psi_, x0, y0, z, phix, phiy):
        return section_kinematics(qb_, qt, qdb_, qdt, omega, psi_, params, x0, y0, z, phix, phiy)

    over_sections = jax.vmap(one_section, in_axes=(None, None, None, 0, 0, 0, 1, 1))
    over_blades = jax.vmap(over_sections, in_axes=(0, 0, 0, None, None, None, None, None))
    return over_blades(qb, qdb, psi, sections.x0, sections.y0, sections.z, sections.phi_x, sections.phi_y)
'''
    fp = _fast_path(der)
    feat_fn = _feature_function(
        "_blade_features", ["s_psi", "c_psi", "omega", "omega_dot"],
        "Monomials of (sin ψ_b, cos ψ_b, Ω, Ω̇) that the blade blocks are linear in (BLADE_FEATURES).",
        [("Om", "omega"), ("Omd", "omega_dot")], fp["struct_state"], fp["monos"])
    afeat_fn = _feature_function(
        "_blade_aero_features", ["qb", "qt", "s_psi", "c_psi"],
        "Monomials of (sin ψ_b, cos ψ_b, q) multiplying the aerodynamic force integrals in F\n"
        "    (AERO_FEATURES).",
        _unpack_common(o, rates=False), fp["aero_state"], fp["a_monos"])
    coef_fn = _coefficient_code(der, fp)
    tfeat_fn = _feature_function(
        "_tower_features", ["omega", "omega_dot"], "Monomials of (Ω, Ω̇) of the tower blocks (TOWER_FEATURES).",
        [("Om", "omega"), ("Omd", "omega_dot")], fp["t_state"], fp["t_monos"])
    nt = len(o.tower_dofs)
    layout = "BLADE_LAYOUT = " + repr(tuple(fp["layout"])) + "\n"
    layout += "TOWER_LAYOUT = " + repr((("M", (nt, nt)), ("C", (nt, nt)), ("K", (nt, nt)), ("F", (nt,)))) + "\n"
    layout += "BLADE_FEATURES = " + repr(tuple(fp["monos"])) + "  # exponents of (s_psi, c_psi, Om, Omd)\n"
    layout += ("AERO_FEATURES = " + repr(tuple(fp["a_monos"])) + "  # exponents of (s_psi, c_psi, "
               + ", ".join(str(x) for x in fp["aero_state"][2:]) + ")\n")
    layout += "TOWER_FEATURES = " + repr(tuple(fp["t_monos"])) + "  # exponents of (Om, Omd)\n\n\n"
    fast_fn = fast_code(der, fp)
    body = "\n\n".join([coef_fn, fast_fn, feat_fn, afeat_fn, tfeat_fn, blade_fn, tower_fn, frames_fn, sec_fn])
    return header + layout + body + template
