"""Assembly: unknowns, equations and the global residual and Jacobian of a network.

The assembler numbers the unknowns in the reference's order (one flow and one pressure per
connection, then each block's internal unknowns), groups same-kind blocks so that each
group's equations are evaluated at once, and adds up

    r(y, ydot, t) = E ydot + F y + c(t)            (groups whose equations are affine with
                                                    constant coefficients: assembled once)
                  + sum of the other groups' residuals, evaluated every Newton iteration.

It knows nothing about physics: blocks state their equations (``block.py``).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..network.model import Network
from ..network.topology import HEART_NAME, BlockSpec, blocks, connections
from .block import Block, Context, Unknowns, port_names
from .blocks import REGISTRY
from .dual import Dual


#: up to this many unknowns the Jacobian is dense (a dense LU is then faster than a sparse one)
DENSE_SIZE = 64


@dataclass
class Group:
    """Same-kind blocks evaluated together: where their unknowns and equations live globally."""

    block: Block
    local: dict[str, int]          # local unknown name -> row of ``cols``
    cols: np.ndarray               # (n_local, n_instances) global unknown indices
    rows: np.ndarray               # (n_equations, n_instances) global equation indices
    constant: bool                 # affine with time-independent coefficients

    def __post_init__(self) -> None:
        #: a group of one block: its unknowns' and equations' indices as a flat array and ints
        self._cols1 = self.cols[:, 0].copy() if self.block.n == 1 else None
        self._rows1 = self.rows[:, 0].tolist() if self.block.n == 1 else None
        self._rows_flat = self.rows.ravel()

    def unknowns(self, y: np.ndarray, ydot: np.ndarray) -> Unknowns:
        if self._cols1 is not None:  # plain floats: much cheaper than 1-element arrays
            return Unknowns(self.local, y[self._cols1].tolist(), ydot[self._cols1].tolist(), self.block.n_in,
                            self.block.n_out)
        return Unknowns(self.local, y[self.cols], ydot[self.cols], self.block.n_in, self.block.n_out)

    def scatter(self, r: np.ndarray, values: list[Any]) -> None:
        """Add the group's equation values (one per equation: an array over the instances, or
        a float for a group of one) to their rows of ``r``. Each row is added to once, so one
        indexed addition gives the same bits as one per equation, at a fraction of the cost."""
        if self._rows1 is not None:
            for row, v in zip(self._rows1, values):
                if isinstance(v, float):
                    r[row] += v
                else:  # a 1-element array (a list parameter's column)
                    r[[row]] += v
            return
        try:
            stacked = np.array(values, dtype=float)
        except ValueError:  # a scalar among the arrays
            stacked = None
        if stacked is not None and stacked.shape == self.rows.shape:
            r[self._rows_flat] += stacked.ravel()
        else:
            for k, v in enumerate(values):
                r[self.rows[k]] += v


@dataclass
class _Linear:
    """The assembled part of constant groups for one mode (steady or not): the blocks' entries,
    and [E | F] made from them when the numpy path first multiplies (the compiled path reads
    the entries alone, so a network over DENSE_SIZE unknowns does not import scipy there)."""

    size: int
    triplets: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # rows, cols, dE, dF

    @functools.cached_property
    def EF(self) -> Any:
        """[E | F]: r_linear = EF @ [ydot; y]; an ndarray up to DENSE_SIZE unknowns, else a
        scipy CSR matrix."""
        rows, cols, dE, dF = self.triplets
        values = np.concatenate([dE, dF])
        at = (np.concatenate([rows, rows]), np.concatenate([cols, cols + self.size]))
        if self.size <= DENSE_SIZE:  # duplicates summed in order, as the sparse constructor does
            ef = np.zeros((self.size, 2 * self.size))
            np.add.at(ef, at, values)
            return ef
        import scipy.sparse as sp  # noqa: PLC0415 - large networks only (its import is slow)

        return sp.csr_matrix((values, at), shape=(self.size, 2 * self.size))


class Assembly:
    """The equations of one network, ready for time integration."""

    def __init__(self, network: Network, period: float) -> None:
        self.network = network
        self.period = period
        specs = blocks(network)
        conns = connections(network)
        names: list[str] = []
        inlet_nodes: dict[str, list[int]] = {s.name: [] for s in specs}
        outlet_nodes: dict[str, list[int]] = {s.name: [] for s in specs}
        for k, (up, down) in enumerate(conns):
            names += [f"flow:{up}:{down}", f"pressure:{up}:{down}"]
            outlet_nodes[up].append(k)
            inlet_nodes[down].append(k)
        kinds = {}
        for s in specs:
            kind = REGISTRY.get(s.type)
            if kind is None:
                raise InputError(f"{s.category} '{s.name}': block type '{s.type}' has no solver element")
            kinds[s.name] = kind
        internal_index: dict[str, dict[str, int]] = {}
        for s in specs:
            internal_index[s.name] = {}
            for local, prefix in kinds[s.name].internal.items():
                internal_index[s.name][local] = len(names)
                names.append(f"{prefix}:{s.name}")
        self.variable_names = names
        self.index = {name: i for i, name in enumerate(names)}
        self.size = len(names)

        # group blocks by kind and port counts, in first-appearance order
        grouped: dict[tuple, list[BlockSpec]] = {}
        for s in specs:
            key = (kinds[s.name], len(inlet_nodes[s.name]), len(outlet_nodes[s.name]))
            grouped.setdefault(key, []).append(s)
        self.groups: list[Group] = []
        self.row_block: list[str] = []
        by_name = {s.name: s for s in specs}

        def lookup(block_name: str, key: str) -> float:
            if block_name not in by_name or key not in by_name[block_name].values:
                raise InputError(f"a block needs parameter '{key}' of block '{block_name}', which the network lacks")
            return float(by_name[block_name].values[key])

        for (kind, n_in, n_out), members in grouped.items():
            block = kind(members, n_in, n_out, period)
            mask = block.nonlinear_mask()
            parts = [(block.subset(mask), False), (block.subset(~mask), True)] if mask.any() and not mask.all() \
                else [(block, not mask.any())]
            for part, affine in parts:
                part.set_bound(part.bind(lookup))
                self.groups.append(self._group(part, affine, inlet_nodes, outlet_nodes, internal_index))
        if len(self.row_block) != self.size:
            raise InputError(
                f"the network has {self.size} unknowns but {len(self.row_block)} equations; "
                "check that every vessel end is connected to exactly one boundary condition or junction"
            )
        self.exact_newton = any(g.block.exact_newton for g in self.groups)
        self.general = [g for g in self.groups if not g.constant]
        #: the groups whose blocks have switches, in the order ``switches`` returns theirs
        self.switched = [g for g in self.general if g.block.switch_names]
        self._linear: dict[bool, _Linear] = {}
        #: each constant group's part of it: (id(group), steady) -> (its block's revision, its
        #: (rows, cols, dE, dF) joined, or None if it has none)
        self._group_linear: dict[tuple[int, bool], tuple[int, tuple | None]] = {}
        self._offset_cache: dict[bool, np.ndarray] = {}
        #: each constant group's static offsets: (id(group), steady) -> (its block's revision, the
        #: values of its rows, in the order of ``Group.rows`` flattened)
        self._group_offset: dict[tuple[int, bool], tuple[int, np.ndarray]] = {}
        self._varying_offset: tuple[Any, np.ndarray | None] = (None, None)
        self._constant_split: tuple[list[Group], list[Group]] | None = None
        #: each group's last values (id(group) -> ((t, steady), values)), until a change
        self._kept_params: dict[int, tuple[tuple[float, bool], Any]] = {}
        #: each group's unknowns at y = ydot = 0 (id(group) -> Unknowns), where c(t) is evaluated
        self._at_zero: dict[int, Unknowns] | None = None
        #: counts changes of parameters or initial-state values (for caches of other modules)
        self.version = 0
        #: counts input ramps set again (``ramps_changed``), which change no other cache's key
        self.ramp_version = 0

    def _group(self, block: Block, affine: bool, inlet_nodes, outlet_nodes, internal_index) -> Group:
        local_names = port_names(block.n_in, block.n_out) + list(block.internal)
        externals = [block.external(s) for s in block.specs]
        local_names += list(externals[0]) if externals else []
        cols = np.empty((len(local_names), block.n), dtype=np.int64)
        for i, s in enumerate(block.specs):
            ids: list[int] = []
            for node in inlet_nodes[s.name] + outlet_nodes[s.name]:
                ids += [2 * node + 1, 2 * node]  # pressure, flow
            ids += [internal_index[s.name][local] for local in block.internal]
            for var in externals[i].values():
                if var not in self.index:
                    raise InputError(f"block '{s.name}' needs the unknown '{var}' (is the heart block {HEART_NAME} there?)")
                ids.append(self.index[var])
            cols[:, i] = ids
        n_eq = block.equations(block.n_in, block.n_out)
        rows = np.empty((n_eq, block.n), dtype=np.int64)
        for i, s in enumerate(block.specs):
            start = len(self.row_block)
            rows[:, i] = np.arange(start, start + n_eq)
            self.row_block += [s.name] * n_eq
        constant = affine and not block.time_dependent and not block.switch_names and not block.has_time_varying(
            [n for n in block._params if n not in block.offset_params])
        return Group(block, {name: k for k, name in enumerate(local_names)}, cols, rows, constant)

    # -- invalidation ------------------------------------------------------------------
    def changed(self, coefficients: bool = True, static_offsets: bool = True) -> None:
        """Forget cached parts after parameters (or initial-state values) change.

        ``coefficients=False``: only additive terms changed; ``static_offsets=False``: only a
        parameter that already varied in time changed (an input ramp set again)."""
        if coefficients:
            self._linear.clear()
        if static_offsets:
            self._offset_cache.clear()
        self._varying_offset = (None, None)
        self._constant_split = None
        self._kept_params.clear()
        self.version += 1

    def ramps_changed(self) -> None:
        """Forget what depends on input ramps' values after one that was a ramp is set again
        (its value, slope and start [s]; which parameters vary in time stays the same): an FMU
        sets its inputs at every communication step, so the compiled path rewrites only the
        ramps' rows of its tables (``ramp_version``), not the whole network."""
        self._varying_offset = (None, None)
        self._kept_params.clear()
        self.ramp_version += 1

    def params(self, g: Group, ctx: Context):
        """``g.block.params(ctx.t, ctx.steady)``, computed once per time and mode: every Newton
        iterate of a step (its switches, residual and Jacobian) reads the same values."""
        key = (ctx.t, ctx.steady)
        kept = self._kept_params.get(id(g))
        if kept is None or kept[0] != key:
            kept = self._kept_params[id(g)] = (key, g.block.params(ctx.t, ctx.steady))
        return kept[1]

    # -- linear part -------------------------------------------------------------------
    def _linear_part(self, steady: bool) -> _Linear:
        part = self._linear.get(steady)
        if part is None:
            ctx = Context(0.0, steady, self.period)
            zeros = np.zeros(self.size)
            r_, c_, e_, f_ = [], [], [], []
            for g in self.groups:
                if g.constant:
                    kept = self._group_linear.get((id(g), steady))
                    if kept is None or kept[0] != g.block.revision:  # an ensemble's rows change few blocks
                        entries = list(self._derivatives(g, zeros, zeros, ctx))
                        kept = self._group_linear[(id(g), steady)] = (
                            g.block.revision, tuple(np.concatenate(x) for x in zip(*entries)) if entries else None)
                    if kept[1] is not None:
                        rows, cols, dE, dF = kept[1]
                        r_.append(rows), c_.append(cols), e_.append(dE), f_.append(dF)
            def cat(xs: list) -> np.ndarray:
                return np.concatenate(xs) if xs else np.zeros(0)

            rows, cols, dE, dF = cat(r_).astype(np.int64), cat(c_).astype(np.int64), cat(e_), cat(f_)
            part = _Linear(self.size, (rows, cols, dE, dF))
            self._linear[steady] = part
        return part

    def offset_parts(self, ctx: Context) -> tuple[np.ndarray, list[Group]]:
        """c(t) of the constant groups whose parameters are constant, and the constant groups
        whose additive terms vary in time (their c(t) is their residual at y = ydot = 0)."""
        if self._constant_split is None:  # which constant groups vary in time, until a change
            varying = [g.block.has_time_varying() for g in self.groups]
            self._constant_split = ([g for g, v in zip(self.groups, varying) if g.constant and not v],
                                    [g for g, v in zip(self.groups, varying) if g.constant and v])
        fixed, varying = self._constant_split
        static = self._offset_cache.get(ctx.steady)
        if static is None:
            static = np.zeros(self.size)
            for g in fixed:  # each group's kept until its block changes (an ensemble's rows change few)
                kept = self._group_offset.get((id(g), ctx.steady))
                if kept is None or kept[0] != g.block.revision:
                    own = self._zero_residual([g], ctx)
                    kept = self._group_offset[(id(g), ctx.steady)] = (g.block.revision, own[g._rows_flat])
                static[g._rows_flat] += kept[1]  # a row is one group's: the bits of one pass over them all
            self._offset_cache[ctx.steady] = static
        return static, varying

    def _offsets(self, ctx: Context) -> np.ndarray:
        """c(t) of the constant groups: their residual at y = ydot = 0."""
        static, varying = self.offset_parts(ctx)
        if not varying:
            return static
        key = (ctx.t, ctx.steady)
        if self._varying_offset[0] != key:
            self._varying_offset = (key, static + self._zero_residual(varying, ctx))
        return self._varying_offset[1]

    def _zero_residual(self, groups: list[Group], ctx: Context) -> np.ndarray:
        c = np.zeros(self.size)
        if self._at_zero is None:
            zeros = np.zeros(self.size)
            self._at_zero = {id(g): g.unknowns(zeros, zeros) for g in self.groups}
        for g in groups:
            g.scatter(c, g.block.residuals(self._at_zero[id(g)], self.params(g, ctx), ctx))
        return c

    # -- evaluation --------------------------------------------------------------------
    def switches(self, y: np.ndarray, ydot: np.ndarray, ctx: Context) -> list[dict[str, Any]]:
        """The blocks' switches at (y, ydot), one dict per group of ``switched``."""
        return [g.block.switches(g.unknowns(y, ydot), self.params(g, ctx), ctx) for g in self.switched]

    def _general_params(self, y: np.ndarray, ydot: np.ndarray, ctx: Context, switches: list[dict[str, Any]] | None):
        """(group, its values) for every group evaluated at each iterate, with the switches
        at (y, ydot) unless given."""
        if self.switched and switches is None:
            switches = self.switches(y, ydot, ctx)
        by_group = {id(g): sw for g, sw in zip(self.switched, switches or ())}
        for g in self.general:
            p = self.params(g, ctx)
            sw = by_group.get(id(g))
            yield g, (p if sw is None else g.block.with_switches(p, sw))

    def residual(self, y: np.ndarray, ydot: np.ndarray, ctx: Context,
                 switches: list[dict[str, Any]] | None = None) -> np.ndarray:
        """r(y, ydot) at ``ctx`` (zero at the solution); ``switches`` as ``switches(y, ydot, ctx)``
        gives them (computed here when not given)."""
        lin = self._linear_part(ctx.steady)
        r = lin.EF @ np.concatenate((ydot, y))
        r += self._offsets(ctx)
        if self.general:
            for g, p in self._general_params(y, ydot, ctx, switches):
                g.scatter(r, g.block.residuals(g.unknowns(y, ydot), p, ctx))
        return r

    def _dual_residuals(self, g: Group, p, y: np.ndarray, ydot: np.ndarray, ctx: Context) -> tuple[list[Any], int]:
        """A group's residuals on dual numbers seeded with its local unknowns (keys j: y_j,
        n_local + j: ydot_j)."""
        Y, YD = y[g.cols], ydot[g.cols]
        if g.block.n == 1:
            Y, YD = Y[:, 0].tolist(), YD[:, 0].tolist()
        n_local = len(g.local)
        u = Unknowns(g.local, [Dual(Y[j], {j: 1.0}) for j in range(n_local)],
                     [Dual(YD[j], {n_local + j: 1.0}) for j in range(n_local)], g.block.n_in, g.block.n_out)
        return g.block.residuals(u, p, ctx), n_local

    def _derivatives(self, g: Group, y: np.ndarray, ydot: np.ndarray, ctx: Context):
        """Per equation and unknown: (rows, cols, dr/dydot, dr/dy) of one group."""
        values, n_local = self._dual_residuals(g, g.block.params(ctx.t, ctx.steady), y, ydot, ctx)
        n = g.block.n
        zero = np.zeros(n)  # read only: the callers concatenate what this yields
        for k, v in enumerate(values):
            if not isinstance(v, Dual):
                continue
            for key, coef in v.grad.items():
                j, rate = (key - n_local, True) if key >= n_local else (key, False)
                # a derivative is an array of the instances or one number for all; np.full,
                # not np.broadcast_to, which took half of an ensemble row's derivatives
                coef = coef if type(coef) is np.ndarray and coef.shape == (n,) and coef.dtype == float \
                    else np.full(n, coef, dtype=float)
                yield g.rows[k], g.cols[j], (coef if rate else zero), (zero if rate else coef)

    def jacobian(self, y: np.ndarray, ydot: np.ndarray, ctx: Context, c_rate: float, c_value: float,
                 switches: list[dict[str, Any]] | None = None):
        """c_rate * dr/dydot + c_value * dr/dy at (y, ydot) (switches as in ``residual``): a dense
        array for small systems (up to ``DENSE_SIZE`` unknowns), else a CSC matrix."""
        rows, cols, dE, dF = self._linear_part(ctx.steady).triplets
        r_, c_, v_ = [rows], [cols], [c_rate * dE + c_value * dF]
        sr: list[int] = []
        sc: list[int] = []
        sv: list[float] = []
        for g, p in self._general_params(y, ydot, ctx, switches):
            values, n_local = self._dual_residuals(g, p, y, ydot, ctx)
            n = g.block.n
            for k, v in enumerate(values):
                if not isinstance(v, Dual):
                    continue
                row = g.rows[k]
                for key, coef in v.grad.items():
                    j, factor = (key - n_local, c_rate) if key >= n_local else (key, c_value)
                    if n == 1:
                        sr.append(row[0])
                        sc.append(g.cols[j, 0])
                        # a parameter array of one instance (a chamber's activation) gives a 1-element coef
                        sv.append(factor * (coef.item() if isinstance(coef, np.ndarray) else float(coef)))
                    else:
                        r_.append(row)
                        c_.append(g.cols[j])
                        v_.append(factor * coef if isinstance(coef, np.ndarray) and coef.shape == (n,)
                                  else np.full(n, factor * coef))
        r_.append(np.array(sr, dtype=np.int64))
        c_.append(np.array(sc, dtype=np.int64))
        v_.append(np.array(sv, dtype=float))
        r, c, v = np.concatenate(r_), np.concatenate(c_), np.concatenate(v_)
        if self.size <= DENSE_SIZE:
            dense = np.zeros((self.size, self.size))
            np.add.at(dense, (r, c), v)
            return dense
        import scipy.sparse as sp  # noqa: PLC0415 - large networks only

        return sp.csc_matrix((v, (r, c)), shape=(self.size, self.size))

    def post_solve(self, y: np.ndarray, switches: list[dict[str, Any]]) -> None:
        """Let blocks zero unknowns after a linear solve, given the switches of the iterate
        (the heart's closed-valve flows)."""
        for g, sw in zip(self.switched, switches):
            for name, switch in g.block.zero_when_off.items():
                off = np.atleast_1d(np.asarray(sw[switch]) < 0.5)
                y[g.cols[g.local[name]][off]] = 0.0

    def initial_state(self, y: np.ndarray, ydot: np.ndarray, steady: bool) -> None:
        """Give blocks the initial state (the reference's initial-state-dependent parameters).

        After a steady start the reference still holds the steady (mean) parameter values at
        this point, so blocks see those; otherwise the values at t = 0.
        """
        for g in self.groups:
            if g.block.initial_params:
                g.block.set_initial(g.block.initial_state(g.unknowns(y, ydot), g.block.params(0.0, steady)))
        self.changed(coefficients=False)

    def block_of_row(self, row: int) -> str:
        return self.row_block[row]
