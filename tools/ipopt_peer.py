#!/usr/bin/env python3
"""IPOPT peer of dynsoar's cycle optimiser: the same problem solved by IPOPT, for comparison.

Rebuilds the *same* direct multiple-shooting transcription that `dynsoar optimize` solves
(eq. 7 right-hand side with the same wind / aero / solar / energy models, RK4 with the same
substeps, the same scaled rows: defects, periodicity, fixes, monotonic heading, eq. 36
clearance, the same bounds, the same scaled objective including the thrust regularisation)
from the JSON that `dynsoar optimize --export-ocp FILE` writes, checks it against the Rust
model (objective and every row at two points must agree to 1e-9 relative, else it stops), and
solves it with IPOPT (CasADi, MUMPS, exact Hessian) from the same initial point z0.

IPOPT gets the scaled variables zeta = z / D and the scaled rows, exactly what the SQP works
on. Two tolerance presets (both run by default):
  strict   tol = 1e-6 (IPOPT's overall scaled NLP error; constraint violation <= 1e-6 too)
  matched  dynsoar's own termination: tol = tol_kkt (2e-3, scaled stationarity and
           complementarity, IPOPT-style s_d dual scaling), constr_viol_tol = tol_feas (1e-6),
           compl_inf_tol = tol_kkt

Setup (not needed by CI; a benchmark tool only):
  python3 -m venv target/ipopt-venv && target/ipopt-venv/bin/pip install casadi numpy

Usage:
  # one export, solved by IPOPT (prints the model check, then wall time, iterations, status,
  # average net power, E_sp and t_f per preset)
  target/release/dynsoar optimize --single-start --json --nodes 100 --export-ocp /tmp/m100.json > /tmp/rust.json
  target/ipopt-venv/bin/python tools/ipopt_peer.py /tmp/m100.json --rust-json /tmp/rust.json

  # benchmark: runs the dynsoar binary and IPOPT --repeat times each and prints medians;
  # everything after `--` goes to `dynsoar optimize` (e.g. --nodes 100 --no-ds)
  target/ipopt-venv/bin/python tools/ipopt_peer.py --bench target/release/dynsoar --repeat 3 -- --nodes 100

Times: `ipopt_s` is the wall time of the IPOPT call alone (CasADi's function construction and
expansion to SX, `setup_s`, is reported separately and not counted); dynsoar's `solve_ms` is
the wall time of `solve_cycle` (single start, single thread).
"""

import argparse
import json
import math
import os

# Single-threaded like the dynsoar single start (set before casadi/MUMPS/BLAS load).
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import resource
import statistics
import subprocess
import sys
import tempfile
import time

try:
    import casadi as ca
    import numpy as np
except ImportError as e:  # pragma: no cover
    sys.exit(
        f"ipopt_peer.py needs casadi and numpy ({e}); install them with\n"
        "  python3 -m venv target/ipopt-venv && target/ipopt-venv/bin/pip install casadi numpy"
    )

AGREE_REL = 1e-9


# ---------------------------------------------------------------- the model (mirrors src/physics)


class Model:
    """Eq. 7 and the power terms, from the export's `model` and `sun` (src/physics/*.rs)."""

    def __init__(self, doc):
        md = doc["model"]
        ac = md["aircraft"]
        self.m = ac["mass_kg"]
        self.b = ac["wing_span_m"]
        self.s_w = ac["wing_area_m2"]
        self.cd0 = ac["cd0"]
        self.k_d = ac["k_d"]
        self.rho = md["rho_kg_m3"]
        self.g = md["g_mps2"]
        w = md["wind"]
        self.profile = w["profile"]
        self.h_floor = max(w["h_floor_m"], md.get("wind_floor_min_m", 1e-3))
        self.sun_dir = doc["sun"]["sun_dir"]
        self.i1 = doc["sun"]["i1_w"]

    # wind.rs: WindProfile::raw
    def _raw(self, h):
        p = self.profile
        kind = p["model"]
        if kind == "power_law":
            v = (h * (1.0 / p["h_ref_m"])) ** p["exponent"] * p["v_ref_mps"]
            return v, v * p["exponent"] / h
        if kind == "log":
            k = p["v_ref_mps"] / math.log(p["h_ref_m"] / p["roughness_m"])
            if isinstance(h, float):
                return math.log(h / p["roughness_m"]) * k, k / h
            return ca.log(h * (1.0 / p["roughness_m"])) * k, k / h
        if kind == "calm":
            return 0.0 * h, 0.0 * h
        raise ValueError(f"unknown wind profile model {kind!r}")

    # wind.rs: WindField::speed_and_gradient (C1 quadratic below the floor, 0 at or below 0)
    def wind(self, h):
        if self.profile["model"] == "calm":
            return 0.0 * h, 0.0 * h
        hf = self.h_floor
        vf, gf = self._raw(hf)
        c = (gf - vf / hf) / hf
        a = 2.0 * vf / hf - gf
        v_hi, g_hi = self._raw(ca.fmax(h, hf))  # safe argument: only used when h >= hf
        hq = ca.fmax(h, 0.0)
        v_lo = hq * a + hq * hq * c
        g_lo = a + hq * (2.0 * c)
        up = h >= hf
        return ca.if_else(up, v_hi, v_lo), ca.if_else(up, g_hi, g_lo)

    # solar.rs: solar_power_w with the eq. 23 wing normal
    def sun_power(self, psi, gamma, mu):
        n1, n2, n3 = self.sun_dir
        if self.i1 <= 0.0 or n3 <= 0.0:
            return 0.0 * psi
        sp, cp = ca.sin(psi), ca.cos(psi)
        sg, cg = ca.sin(gamma), ca.cos(gamma)
        sm, cm = ca.sin(mu), ca.cos(mu)
        nw = [sm * cp - sg * cm * sp, -(sm * sp) - sg * cm * cp, cm * cg]
        c = nw[0] * n1 + nw[1] * n2 + nw[2] * n3
        return ca.if_else(c > 0.0, c * self.i1, 0.0)

    # dynamics.rs rates + powers, integrate.rs augmented_rates
    def augmented_rates(self, z, u):
        v, psi, gamma, h = z[0], z[1], z[2], z[3]
        mu, cl, thrust = u[0], u[1], u[2]
        qs = v * v * (0.5 * self.rho * self.s_w)
        lift = qs * cl
        drag = qs * (cl * cl * self.k_d + self.cd0)
        vw, gw = self.wind(h)
        sp, cp = ca.sin(psi), ca.cos(psi)
        sg, cg = ca.sin(gamma), ca.cos(gamma)
        sm, cm = ca.sin(mu), ca.cos(mu)
        m, g = self.m, self.g
        h_dot = v * sg
        vw_dot = gw * h_dot
        v_dot = (thrust - drag) * (1.0 / m) - sg * g - vw_dot * cg * sp
        psi_dot = (lift * sm * (1.0 / m) - vw_dot * cp) / (v * cg)
        gamma_dot = (lift * cm * (1.0 / m) + vw_dot * sg * sp - cg * g) / v
        return [
            v_dot,
            psi_dot,
            gamma_dot,
            h_dot,
            v * cg * sp + vw,
            v * cg * cp,
            self.sun_power(psi, gamma, mu),
            thrust * v,
            -(gw * v * v * sg * cg * sp * m),
            drag * v,
        ]


# ---------------------------------------------------------- the transcription (transcription.rs)


class Transcription:
    def __init__(self, doc):
        self.doc = doc
        self.model = Model(doc)
        o = doc["ocp"]
        t = doc["transcription"]
        self.M = o["nodes"]
        self.substeps = max(1, o["substeps"])
        self.sign = -1.0 if o["turn_sign"] < 0 else 1.0
        self.n = t["n"]
        assert self.n == 9 * self.M + 7, "export: n != 9 M + 7"
        self.scale = np.array(t["scale"], dtype=float)
        self.lb = np.array([-np.inf if v is None else v for v in t["lb"]], dtype=float)
        self.ub = np.array([np.inf if v is None else v for v in t["ub"]], dtype=float)
        self.ss = t["state_scale"]
        self.objective = o["objective"]
        self.p_scale = t["power_scale_w"]
        self.e_scale = t["energy_scale_j"]
        self.reg = t["thrust_reg"]
        self.reg_scale = t["thrust_reg_scale_n"]
        self.rate_coefs = t.get("rate_coefs", [0.0, 0.0, 0.0])
        self.free_heading = o["free_heading"]
        self.h_min = o["h_min_m"]
        self.b2 = 0.5 * self.model.b
        self.n_eq = t["n_eq"]
        self.n_ineq = t["n_ineq"]
        self._stage = self._stage_function()

    def _stage_function(self):
        """F(w_k) -> (x_end, [E_sun, E_T, E_wind, E_D], f_k), w_k = [x_k, u_k, t_f]."""
        w = ca.SX.sym("w", 10)
        tf = w[9]
        u = [w[6], w[7], w[8]]
        dt = tf * (1.0 / self.M) * (1.0 / self.substeps)
        z = [w[i] for i in range(6)] + [0.0] * 4
        f = self.model.augmented_rates
        for _ in range(self.substeps):
            half = dt * 0.5
            k1 = f(z, u)
            k2 = f([z[i] + k1[i] * half for i in range(10)], u)
            k3 = f([z[i] + k2[i] * half for i in range(10)], u)
            k4 = f([z[i] + k3[i] * dt for i in range(10)], u)
            sixth = dt * (1.0 / 6.0)
            z = [z[i] + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * sixth for i in range(10)]
        esp = z[6] - z[7]
        if self.objective == "avg_power":
            obj = -(esp / tf) * (1.0 / self.p_scale)
        elif self.objective == "cycle_energy":
            obj = -esp * (1.0 / self.e_scale)
        else:
            raise ValueError(f"unknown objective {self.objective!r}")
        tn = w[8] * (1.0 / self.reg_scale)
        obj = obj + tn * tn * (self.reg / self.M)
        return ca.Function(
            "stage", [w], [ca.vertcat(*z[:6]), ca.vertcat(*z[6:]), obj], ["w"], ["xe", "e", "f"]
        )

    def build(self, zeta):
        """Scaled objective, equality rows, inequality rows and energies at z = D zeta (MX)."""
        M = self.M
        z = zeta * ca.DM(self.scale)
        itf = 9 * M + 6
        idx_w = [9 * k + i for k in range(M) for i in range(9)]
        W = ca.vertcat(ca.reshape(z[idx_w], 9, M), ca.repmat(z[itf], 1, M))
        xe, e, fk = self._stage.map(M)(W)
        idx_next = [9 * (k + 1) + i for k in range(M) for i in range(6)]
        Xn = ca.reshape(z[idx_next], 6, M)
        inv_ss = ca.repmat(ca.DM([1.0 / s for s in self.ss]), 1, M)
        c = [ca.reshape((Xn - xe) * inv_ss, 6 * M, 1)]
        i0, im = 0, 9 * M
        for i in (0, 2, 3, 4, 5):
            c.append((z[im + i] - z[i0 + i]) / self.ss[i])
        c.append((z[im + 1] - z[i0 + 1] - self.sign * 2.0 * math.pi) / self.ss[1])
        c.append(z[i0 + 4] / self.ss[4])
        c.append(z[i0 + 5] / self.ss[5])
        c.append(z[i0 + 1] / self.ss[1])
        g = []
        if not self.free_heading:
            psi_next = z[[9 * (k + 1) + 1 for k in range(M)]]
            psi_now = z[[9 * k + 1 for k in range(M)]]
            g.append(self.sign * (psi_next - psi_now) / self.ss[1])
        smu = ca.sin(z[[9 * k + 6 for k in range(M)]])
        h_now = z[[9 * k + 3 for k in range(M)]]
        h_next = z[[9 * (k + 1) + 3 for k in range(M)]]
        rows = [
            (h_now + self.b2 * smu - self.h_min) / self.ss[3],
            (h_now - self.b2 * smu - self.h_min) / self.ss[3],
            (h_next + self.b2 * smu - self.h_min) / self.ss[3],
            (h_next - self.b2 * smu - self.h_min) / self.ss[3],
        ]
        # interleave: for k: (j = k, +), (j = k, -), (j = k+1, +), (j = k+1, -)
        g.append(ca.reshape(ca.horzcat(*rows).T, 4 * M, 1))
        # Clearance between the nodes (transcription.rs mid_height_m): the cubic Hermite
        # midpoint of the height from the node heights and climb rates V sin(gamma).
        v_now = z[[9 * k for k in range(M)]]
        v_next = z[[9 * (k + 1) for k in range(M)]]
        g_now = z[[9 * k + 2 for k in range(M)]]
        g_next = z[[9 * (k + 1) + 2 for k in range(M)]]
        dt8 = z[itf] / (8.0 * M)
        h_mid = 0.5 * (h_now + h_next) + dt8 * (v_now * ca.sin(g_now) - v_next * ca.sin(g_next))
        mid = [
            (h_mid + self.b2 * smu - self.h_min) / self.ss[3],
            (h_mid - self.b2 * smu - self.h_min) / self.ss[3],
        ]
        g.append(ca.reshape(ca.horzcat(*mid).T, 2 * M, 1))
        f = ca.sum2(fk)
        # Control-smoothness penalty (transcription.rs rate_penalty), cyclic in k.
        for j, cj in enumerate(self.rate_coefs):
            if cj > 0.0:
                uj = z[[9 * k + 6 + j for k in range(M)]]
                uj_next = z[[9 * ((k + 1) % M) + 6 + j for k in range(M)]]
                d = (uj_next - uj) / self.scale[6 + j]
                f = f + cj * ca.sumsqr(d)
        energy = ca.sum2(e)
        return f, ca.vertcat(*c), ca.vertcat(*g), energy, z[itf]

    def violation(self, z, c, g):
        """Scaled constraint violation (inf-norm) as transcription.rs `violation`."""
        v = max([0.0] + [abs(x) for x in c] + [-x for x in g])
        with np.errstate(invalid="ignore"):
            lo = np.where(np.isfinite(self.lb), (self.lb - z) / self.scale, -np.inf)
            hi = np.where(np.isfinite(self.ub), (z - self.ub) / self.scale, -np.inf)
        return max(v, float(lo.max()), float(hi.max()))


# ------------------------------------------------------------------------------- the peer solve


def rel_err(a, b):
    a = np.atleast_1d(np.asarray(a, dtype=float)).ravel()
    b = np.atleast_1d(np.asarray(b, dtype=float)).ravel()
    if a.shape != b.shape:
        return float("inf")
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def check_model(tr, evalf, doc, quiet=False):
    """Evaluate the CasADi model at the Rust reference points; return the worst relative error."""
    worst = 0.0
    for ref in doc["reference"]:
        z = np.array(ref["z"], dtype=float)
        f, c, g, e, _ = evalf(z / tr.scale)
        f, c, g, e = float(f), np.array(c).ravel(), np.array(g).ravel(), np.array(e).ravel()
        re = ref["energy_j"]
        errs = {
            "f": rel_err(f, ref["f"]),
            "c": rel_err(c, ref["c"]),
            "g": rel_err(g, ref["g"]),
            "energy": rel_err(e, [re["sun"], re["thrust"], re["wind"], re["drag"]]),
        }
        w = max(errs.values())
        worst = max(worst, w)
        if not quiet:
            print(
                f"model check at {ref['label']:<18}: f {float(f):+.12e} (Rust {ref['f']:+.12e}); "
                f"|c|_inf {np.max(np.abs(c)):.6e} (Rust {ref['c_inf']:.6e}); "
                f"|g|_inf {np.max(np.abs(g)):.6e} (Rust {ref['g_inf']:.6e}); "
                "rel. errors " + ", ".join(f"{k} {v:.1e}" for k, v in errs.items())
            )
    return worst


def presets(doc):
    sq = doc.get("sqp", {"tol_kkt": 2e-3, "tol_feas": 1e-6})
    return {
        "strict": {"ipopt.tol": 1e-6},
        "matched": {
            "ipopt.tol": sq["tol_kkt"],
            "ipopt.constr_viol_tol": sq["tol_feas"],
            "ipopt.compl_inf_tol": sq["tol_kkt"],
        },
    }


class Peer:
    def __init__(self, doc):
        t0 = time.perf_counter()
        self.doc = doc
        self.tr = Transcription(doc)
        zeta = ca.MX.sym("zeta", self.tr.n)
        f, c, g, energy, tf = self.tr.build(zeta)
        self.evalf = ca.Function("eval", [zeta], [f, c, g, energy, tf])
        self.nlp = {"x": zeta, "f": f, "g": ca.vertcat(c, g)}
        self.n_eq = c.shape[0]
        self.n_in = g.shape[0]
        assert self.n_eq == self.tr.n_eq and self.n_in == self.tr.n_ineq, "row counts differ"
        self.lbx = self.tr.lb / self.tr.scale
        self.ubx = self.tr.ub / self.tr.scale
        self.lbg = np.zeros(self.n_eq + self.n_in)
        self.ubg = np.concatenate([np.zeros(self.n_eq), np.full(self.n_in, np.inf)])
        self.x0 = np.array(doc["z0"], dtype=float) / self.tr.scale
        self.setup_s = time.perf_counter() - t0
        self.solvers = {}

    def solver(self, preset, extra):
        key = preset + repr(sorted(extra.items()))
        if key not in self.solvers:
            t0 = time.perf_counter()
            opts = {
                "expand": True,
                "print_time": False,
                "ipopt.linear_solver": "mumps",
                "ipopt.hessian_approximation": "exact",
                "ipopt.max_iter": 3000,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
            }
            opts.update(presets(self.doc)[preset])
            opts.update(extra)
            self.solvers[key] = ca.nlpsol(f"ipopt_{preset}", "ipopt", self.nlp, opts)
            self.setup_s += time.perf_counter() - t0
        return self.solvers[key]

    def solve(self, preset, extra=None, z_start=None):
        s = self.solver(preset, extra or {})
        x0 = self.x0 if z_start is None else np.asarray(z_start, dtype=float) / self.tr.scale
        t0 = time.perf_counter()
        c0 = time.process_time()
        r = s(x0=x0, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        st = s.stats()
        zeta = np.array(r["x"]).ravel()
        f, c, g, e, tf = self.evalf(zeta)
        c, g, e = np.array(c).ravel(), np.array(g).ravel(), np.array(e).ravel()
        tf = float(tf)
        z = zeta * self.tr.scale
        esp = e[0] - e[1]
        psi = z[[9 * k + 1 for k in range(self.tr.M + 1)]]
        return {
            "preset": preset,
            "status": st.get("return_status"),
            "success": bool(st.get("success")),
            "iterations": int(st.get("iter_count", -1)),
            "ipopt_s": wall,
            "cpu_s": cpu,
            # CasADi's own split: time in the NLP function evaluations (f, g, their
            # derivatives, the Lagrangian Hessian); the rest is IPOPT + MUMPS.
            "eval_s": sum(
                float(st.get(f"t_wall_{k}", 0.0))
                for k in ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l", "nlp_grad")
            ),
            "f_scaled": float(f),
            "avg_net_power_w": esp / tf,
            "e_sp_j": esp,
            "tf_s": tf,
            "violation": self.tr.violation(z, c, g),
            "turn": float(psi[-1] - psi[0]),
            "z": [float(v) for v in z],
        }


def pack_rust(rust, M):
    """The variable vector z of a `dynsoar optimize --json` trajectory."""
    t = rust["trajectory"]
    if len(t["mu_rad"]) != M:
        return None
    z = np.zeros(9 * M + 7)
    keys = ["v_mps", "psi_rad", "gamma_rad", "h_m", "x_m", "y_m"]
    for k in range(M + 1):
        z[9 * k : 9 * k + 6] = [t[q][k] for q in keys]
        if k < M:
            z[9 * k + 6 : 9 * k + 9] = [t["mu_rad"][k], t["cl"][k], t["thrust_n"][k]]
    z[9 * M + 6] = rust["tf_s"]
    return z


def median(xs):
    return statistics.median(xs) if xs else float("nan")


def run_dynsoar(binary, args, export_path):
    cmd = [binary, "optimize", "--single-start", "--json", "--export-ocp", export_path] + args
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = json.loads(out)
    # CPU time of the whole process (parsing, export, solve): an upper bound of the solve's.
    r["process_cpu_s"] = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    return r


def print_result(r):
    print(
        f"IPOPT {r['preset']:<8} {r['status']:<22} {r['iterations']:4d} it  "
        f"{r['ipopt_s']:8.3f} s (cpu {r['cpu_s']:.3f} s, evals {r['eval_s']:.3f} s)  avg net power {r['avg_net_power_w']:+9.4f} W  "
        f"E_sp {r['e_sp_j']:+10.3f} J  t_f {r['tf_s']:7.3f} s  violation {r['violation']:.1e}"
    )


WARM_START = {
    "ipopt.mu_init": 1e-6,
    "ipopt.bound_push": 1e-9,
    "ipopt.bound_frac": 1e-9,
    "ipopt.slack_bound_push": 1e-9,
    "ipopt.slack_bound_frac": 1e-9,
}


def polish(batch_path, out_path, force):
    """IPOPT strict from each export's `z_best` (a best-known point), for the quality data."""
    with open(batch_path) as fh:
        batch = json.load(fh)
    out = []
    for item in batch["problems"]:
        doc = item["export"]
        peer = Peer(doc)
        worst = check_model(peer.tr, peer.evalf, doc, quiet=True)
        if worst > AGREE_REL and not force:
            print(f"{item['id']}: model check failed ({worst:.1e}), skipped", flush=True)
            continue
        r = peer.solve("strict", extra=WARM_START, z_start=item["z_best"])
        r["id"] = item["id"]
        r["start_w"] = item.get("avg_net_power_w")
        r["setup_s"] = peer.setup_s
        out.append(r)
        print(
            f"{item['id']}: {r['status']}, {r['iterations']} it, {r['avg_net_power_w']:+.4f} W "
            f"(from {item.get('avg_net_power_w', float('nan')):+.4f} W), violation {r['violation']:.1e}",
            flush=True,
        )
        with open(out_path, "w") as fh:
            json.dump({"results": out}, fh)


def main():
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="See the module docstring (top of this file) and README section 'IPOPT peer'.",
    )
    ap.add_argument("export", nargs="?", help="JSON written by `dynsoar optimize --export-ocp`")
    ap.add_argument("--rust-json", help="the `dynsoar optimize --json` output to compare with")
    ap.add_argument("--bench", metavar="DYNSOAR", help="run this dynsoar binary and IPOPT")
    ap.add_argument("--repeat", type=int, default=3, help="timing repetitions (medians)")
    ap.add_argument(
        "--preset", choices=["strict", "matched", "both"], default="both", help="IPOPT tolerances"
    )
    ap.add_argument("--json-out", help="write the results as JSON here")
    ap.add_argument("--force", action="store_true", help="solve even if the model check fails")
    ap.add_argument(
        "--polish",
        nargs=2,
        metavar=("BATCH", "OUT"),
        help="polish a batch written by `dynsoar quality ipopt-export`: IPOPT strict started at "
        "each problem's best known point z_best; results (with z) written to OUT for "
        "`dynsoar quality ipopt-import`",
    )
    argv = sys.argv[1:]
    extra_args = argv[argv.index("--") + 1 :] if "--" in argv else []
    a = ap.parse_args(argv[: argv.index("--")] if "--" in argv else argv)
    names = ["strict", "matched"] if a.preset == "both" else [a.preset]
    if a.polish:
        polish(a.polish[0], a.polish[1], a.force)
        return

    rust_runs = []
    if a.bench:
        tmp = tempfile.mkdtemp(prefix="ipopt_peer_")
        export = os.path.join(tmp, "ocp.json")
        for _ in range(max(1, a.repeat)):
            rust_runs.append(run_dynsoar(a.bench, extra_args, export))
    elif a.export:
        export = a.export
        if a.rust_json:
            with open(a.rust_json) as fh:
                rust_runs.append(json.load(fh))
    else:
        ap.error("give an export file or --bench DYNSOAR")

    with open(export) as fh:
        doc = json.load(fh)
    if doc.get("format") != "dynsoar-ocp":
        sys.exit(f"{export}: not a dynsoar-ocp export")
    o = doc["ocp"]
    print(
        f"problem: M = {o['nodes']}, {o['substeps']} RK4 substeps, objective {o['objective']}, "
        f"turn sign {o['turn_sign']:+.0f}, wind {doc['model']['wind']['profile']['model']}, "
        f"I_1 = {doc['sun']['i1_w']:.2f} W, casadi {ca.__version__}"
    )
    peer = Peer(doc)
    worst = check_model(peer.tr, peer.evalf, doc)
    ok = worst <= AGREE_REL
    print(
        f"model agreement: worst relative error {worst:.2e} "
        f"({'OK' if ok else 'FAILED'}, required <= {AGREE_REL:.0e})"
    )
    if not ok and not a.force:
        sys.exit(2)

    results = {n: [] for n in names}
    for n in names:
        for _ in range(max(1, a.repeat if a.bench else 1)):
            r = peer.solve(n)
            results[n].append(r)
            print_result(r)
    print(f"CasADi setup (function construction, SX expansion, nlpsol): {peer.setup_s:.2f} s")

    summary = {"nodes": o["nodes"], "args": extra_args, "model_rel_err": worst, "ipopt": {}}
    for n in names:
        rs = results[n]
        summary["ipopt"][n] = {
            "status": [r["status"] for r in rs],
            "iterations": median([r["iterations"] for r in rs]),
            "ipopt_s_median": median([r["ipopt_s"] for r in rs]),
            "ipopt_s_all": [r["ipopt_s"] for r in rs],
            "cpu_s_median": median([r["cpu_s"] for r in rs]),
            "eval_s_median": median([r["eval_s"] for r in rs]),
            "avg_net_power_w": rs[0]["avg_net_power_w"],
            "e_sp_j": rs[0]["e_sp_j"],
            "tf_s": rs[0]["tf_s"],
            "violation": rs[0]["violation"],
        }
    if rust_runs:
        r0 = rust_runs[0]
        summary["dynsoar"] = {
            "status": [r["status"] for r in rust_runs],
            "iterations": median([r["iterations"] for r in rust_runs]),
            "solve_ms_median": median([r["solve_ms"] for r in rust_runs]),
            "solve_ms_all": [r["solve_ms"] for r in rust_runs],
            "process_cpu_s_median": median([r.get("process_cpu_s", float("nan")) for r in rust_runs]),
            "avg_net_power_w": r0["avg_net_power_w"],
            "e_sp_j": r0["e_sp_j"],
            "tf_s": r0["tf_s"],
        }
        d = summary["dynsoar"]
        starts = r0.get("starts", [])
        if len(starts) > 1:
            print(
                "note: dynsoar's first start did not converge; it used fallbacks ("
                + ", ".join(f"{x['label']}: {x['status']}" for x in starts)
                + "), so its result need not come from z0"
            )
        cpu = d["process_cpu_s_median"]
        cpu_txt = "n/a" if math.isnan(cpu) else f"{cpu:.3f} s"
        print(
            f"dynsoar SQP      {d['status'][0]:<22} {d['iterations']:4.0f} it  "
            f"{d['solve_ms_median'] / 1e3:8.3f} s (process cpu {cpu_txt})  avg net power {d['avg_net_power_w']:+9.4f} W  "
            f"E_sp {d['e_sp_j']:+10.3f} J  t_f {d['tf_s']:7.3f} s  (median of {len(rust_runs)})"
        )
        for n in names:
            s = summary["ipopt"][n]
            dp = s["avg_net_power_w"] - d["avg_net_power_w"]
            same = abs(dp) <= 1e-3 * max(1.0, abs(d["avg_net_power_w"]))
            print(
                f"  vs IPOPT {n:<8}: IPOPT takes {s['ipopt_s_median'] / (d['solve_ms_median'] / 1e3):.2f}x "
                f"the time, objective difference {dp:+.4f} W "
                f"({'same optimum' if same else 'DIFFERENT local optimum'})"
            )
    if rust_runs:
        zr = pack_rust(rust_runs[0], o["nodes"])
        if zr is not None and rust_runs[0].get("turn_sign", 1.0) * o["turn_sign"] > 0:
            # Started at dynsoar's point with a small barrier and bound push, so that IPOPT
            # stays there if it is a local optimum (a cold interior-point start would leave it).
            warm = {
                "ipopt.mu_init": 1e-6,
                "ipopt.bound_push": 1e-9,
                "ipopt.bound_frac": 1e-9,
                "ipopt.slack_bound_push": 1e-9,
                "ipopt.slack_bound_frac": 1e-9,
            }
            r = peer.solve("strict", extra=warm, z_start=zr)
            r["preset"] = "strict, started at the dynsoar solution (mu_init 1e-6)"
            summary["ipopt_from_dynsoar"] = r
            print(
                f"IPOPT strict from the dynsoar solution: {r['status']}, {r['iterations']} it, "
                f"avg net power {r['avg_net_power_w']:+.4f} W (dynsoar "
                f"{rust_runs[0]['avg_net_power_w']:+.4f} W): "
                + (
                    "dynsoar's point is a local optimum within its tolerance"
                    if abs(r["avg_net_power_w"] - rust_runs[0]["avg_net_power_w"])
                    <= 1e-2 * max(1.0, abs(rust_runs[0]["avg_net_power_w"]))
                    else "IPOPT moves away from dynsoar's point"
                )
            )
    summary["load_average"] = os.getloadavg()
    if a.json_out:
        with open(a.json_out, "w") as fh:
            json.dump(summary, fh, indent=1)


if __name__ == "__main__":
    main()
