"""Chapter 5 as derivatives: the envelope sensitivities of the re-optimised range to the
agonists' MMAX, VMAX, MXOO and SEXM (``throwsim optimize --wrt``), beside the slopes of
the range re-optimised at -1 % and +1 % of each number (docs/gradients.md prints the
table this writes).

Run from the repository after ``cargo build --release`` (or name the binary with
THROWSIM=/path/to/throwsim): ``python3 examples/python/chapter5_derivatives.py``.
Only the standard library is needed.
"""

import json
import os
import subprocess

BIN = os.environ.get("THROWSIM", "target/release/throwsim")
SEARCH = ["optimize", "--search", "gradient", "--vary", "SE.on_s,EE.on_s,WF.on_s",
          "--hops", "0", "--quiet", "--threads", "1", "--json"]
NUMBERS = [f"muscles.{m}.{f}" for m in ("SE", "EE", "WF")
           for f in ("mmax_nm", "mvvm_rad_s", "mxoo_deg", "sexm_deg")]


def optimize(*extra):
    out = subprocess.run([BIN, *SEARCH, *extra], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main():
    at = optimize(*[a for n in NUMBERS for a in ("--wrt", n)])
    print(f"optimum {at['final_range_m']:.4f} m, KKT residual "
          f"{at['sensitivity_kkt_residual_m_per_s']:.3f} m/s of "
          f"{at['range_gradient_m_per_s']:.1f} m/s")
    print("| number | value | dL*/dp, envelope | per +1 % (m) | re-optimised at ±1 %: slope "
          "| times held: dL/dp |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for n in NUMBERS:
        value = spec_value(n)
        h = 0.01 * abs(value)
        up = optimize("--set", f"{n}={value + h!r}")["final_range_m"]
        down = optimize("--set", f"{n}={value - h!r}")["final_range_m"]
        d = at["sensitivity"][n]
        print(f"| `{n}` | {value:g} | {d:+.5f} | {d * 0.01 * value:+.4f} | "
              f"{(up - down) / (2 * h):+.5f} | {at['sensitivity_at_fixed_times'][n]:+.5f} |")


def spec_value(path):
    """The number at PATH in the bundled spec, read from `throwsim throw --wrt`'s table."""
    out = subprocess.run([BIN, "throw", "--wrt", path], capture_output=True, text=True,
                         check=True).stdout
    row = next(line for line in out.splitlines() if line.split()[:1] == [path])
    return float(row.split()[1])


if __name__ == "__main__":
    main()
