"""The benchmark's pure parts (benchmark.py measures, this judges and writes): the verdict of
every target, the growth of time per ray, the mask of pixels away from silhouettes and shadow
edges, the count of pixels darker than a reference, and the Markdown of benchmark.md.

Nothing here times or renders anything, so all of it is tested on hand-made inputs
(tests/core/test_26_benchmark_report.py).
"""

from __future__ import annotations

import statistics

# ---------------------------------------------------------------- verdicts


def verdict(target: str, measured: str, met: bool | None, note: str = "") -> dict:
    """One target: what it asks, what was measured, and whether it is met (None: not measured
    in this run, e.g. an option not given)."""
    return {"target": target, "measured": measured, "met": met, "note": note}


def verdict_line(v: dict) -> str:
    """``target: measured value (met / not met)``, the line benchmark.md gives each target."""
    word = {True: "met", False: "not met", None: "not measured"}[v["met"]]
    note = f"; {v['note']}" if v.get("note") else ""
    return f"{v['target']}: {v['measured']} ({word}{note})"


def at_most(value, limit) -> bool | None:
    return None if value is None else bool(value <= limit)


def below(value, limit) -> bool | None:
    return None if value is None else bool(value < limit)


def at_least(value, limit) -> bool | None:
    return None if value is None else bool(value >= limit)


def growth(small_us: float | None, big_us: float | None) -> float | None:
    """How many times the time per ray grew from the small scene to the big one (None when
    either was not measured or the small one took no time)."""
    if small_us is None or big_us is None or small_us <= 0:
        return None
    return round(big_us / small_us, 2)


def best(runs: list[dict], key: str = "cpu_seconds") -> dict | None:
    """The least disturbed of several runs of one variant (the smallest ``key``), ignoring
    failed runs; None when every run failed."""
    ok = [r for r in runs if "error" not in r and r.get(key) is not None]
    return min(ok, key=lambda r: r[key]) if ok else None


# ---------------------------------------------------------------- the dense-mesh targets


def _dense(res, scene, python=None, algorithm="C"):
    """The dense section's row of ``scene`` in ``python`` (this interpreter when None)."""
    python = python or res.get("python")
    for r in res.get("dense", []):
        if r.get("scene") == scene and r.get("python") == python and "error" not in r:
            if r.get("algorithm", "C") == algorithm:
                return r
    return None


def dense_targets(res) -> list[dict]:
    """C's growth per ray from the Cornell box to the 70k scan; the 70k render's time on one
    core and peak memory; the 1M render's peak memory."""
    box, scan, big = (_dense(res, s) for s in ("cornell", "scan 70000", "scan 1000000"))
    g = growth(box and box["us_per_ray"], scan and scan["us_per_ray"])
    out = [
        verdict(
            "C per ray, Cornell box (18 polygons) -> 70k scan, <= 4x",
            f"{g}x ({box['us_per_ray']} -> {scan['us_per_ray']} us, processor)" if g else "-",
            at_most(g, 4.0),
        )
    ]
    cpu = scan and scan["cpu_seconds"]
    out.append(
        verdict(
            f"70k scan at {scan['image'] if scan else '640x480'}, depth 2, two lights, C, one "
            "core, < 15 s",
            f"{cpu} processor s ({scan['seconds']} s wall)" if scan else "-",
            below(cpu, 15.0),
        )
    )
    for row, name, limit in ((scan, "70k", 1024), (big, "1M", 2048)):
        mb = row and round(row["peak_rss_mb"])
        out.append(
            verdict(
                f"{name} scan, C, peak memory < {limit // 1024} GB",
                f"{mb} MB" if row else "-",
                below(mb, limit),
            )
        )
    return out + [_numpy_target(res)]


def _numpy_target(res) -> dict:
    """numpy 2.x against this interpreter's numpy on the largest scene both rendered."""
    rows = [r for r in res.get("dense", []) if "error" not in r and r.get("algorithm") == "C"]
    mine = {r["scene"]: r for r in rows if r["python"] == res.get("python")}
    theirs = [r for r in rows if r["python"] != res.get("python") and r["scene"] in mine]
    name = "numpy 2.x vs 1.26 on the largest scene, <= 1.10x"
    if not theirs:
        return verdict(name, "no --python interpreter given", None)
    r = max(theirs, key=lambda r: r["polygons"])
    ratio = round(r["cpu_seconds"] / mine[r["scene"]]["cpu_seconds"], 3)
    measured = (
        f"{ratio}x on {r['scene']} (numpy {r['numpy']} {r['cpu_seconds']} s, numpy "
        f"{mine[r['scene']]['numpy']} {mine[r['scene']]['cpu_seconds']} s, processor)"
    )
    return verdict(name, measured, at_most(ratio, 1.10))


def _speedup_target(name, w, limit=1.7) -> dict:
    if not w:
        return verdict(name, "section not run", None)
    if "error" in w:
        return verdict(name, f"failed: {w['error']}", False)
    same = w.get("same_pixels")
    measured = (
        f"{w['one_worker_seconds']} s -> {w['two_workers_seconds']} s = {w['speedup']}x, "
        f"same pixels: {same}{_speedup_extra(w)}"
    )
    return verdict(name, measured, bool(w["speedup"] >= limit and same))


def _speedup_extra(w) -> str:
    """The figures beside the judged one: kept (standby) workers, the first F12."""
    if "standby_seconds" in w:
        return f"; kept as standby workers: {w['standby_seconds']} s = {w['standby_speedup']}x"
    if "first_f12_seconds" in w:
        a, b = w["first_f12_seconds"]
        return f"; the first F12 of a session: {a} s -> {b} s = {w['first_f12_speedup']}x"
    return ""


def worker_targets(res) -> list[dict]:
    w = res.get("workers")
    scene = w["scene"] if w and "scene" in w else "70k scan, C, 640x480"
    out = [_speedup_target(f"2 workers vs 1 (--workers 2), {scene}, >= 1.7x", w)]
    f12 = res.get("blender")
    scene = f12["scene"] if f12 and "scene" in f12 else "F12 at 1920x1080 (bpy, --blender)"
    out.append(_speedup_target(f"2 workers vs 1, {scene}, later F12s, >= 1.7x", f12))
    d = res.get("dask")
    name = "2-worker Dask LocalCluster vs 2 local workers, within 20%"
    if not d:
        out.append(verdict(name, "not run (--dask not given)", None))
    elif "error" in d:
        out.append(verdict(name, f"failed: {d['error']}", False))
    else:
        measured = (
            f"Dask {d['dask_seconds']} s, local {d['local_seconds']} s = {d['ratio']}x, "
            f"same pixels: {d['same_pixels']}"
        )
        out.append(verdict(name, measured, bool(d["ratio"] <= 1.2 and d["same_pixels"])))
    return out


def paired_ratio(row, a, b) -> float:
    """The median over the rounds of a pair's ratio, a's seconds over b's in each round
    (benchmark.PAIRS: the two renders side by side); for a row without pairs, the ratio of the
    best times."""
    rounds = row.get("paired", {}).get(f"{a}/{b}")
    if not rounds:
        return row["seconds"][a] / row["seconds"][b]
    return statistics.median(rounds)


def coherence_targets(res) -> list[dict]:
    """B n=4 against A on every held-out scene and room.json; B-adaptive n=8 against B n=3's
    error and B n=2's time (each scene must meet it). The times compared are each round's
    pair, the median over the rounds (paired_ratio)."""
    rows = res.get("coherence")
    names = (
        "B n=4 vs A at 640x480, held-out scenes and room.json, >= 3.5x each",
        "B-adaptive n=8 max error vs A <= B n=3's, each scene",
        "B-adaptive n=8 time < B n=2's, each scene",
    )
    if not rows:
        return [verdict(n, "not run", None) for n in names]
    speed = [(r["scene"], paired_ratio(r, "A", "B4")) for r in rows]
    err = [(r["scene"], r["max_error"]["Bad8"], r["max_error"]["B3"]) for r in rows]
    fast = [(r["scene"], paired_ratio(r, "B2", "Bad8")) for r in rows]
    return [
        verdict(
            names[0],
            ", ".join(f"{s} {x:.2f}x" for s, x in speed),
            all(x >= 3.5 for _, x in speed),
            _failing(s for s, x in speed if x < 3.5),
        ),
        verdict(
            names[1],
            ", ".join(f"{s} {a:.3g} vs {b:.3g}" for s, a, b in err),
            all(a <= b for _, a, b in err),
            _failing(s for s, a, b in err if a > b),
        ),
        verdict(
            names[2],
            ", ".join(f"{s} B2/Bad8 {x:.2f}x" for s, x in fast),
            all(x > 1 for _, x in fast),
            _failing(s for s, x in fast if x <= 1),
        ),
    ]


def frontier_targets(res) -> list[dict]:
    """Whether some tolerance of B-adaptive n=8 reaches B n=3's max error with fewer primary
    rays than B n=2, on each frontier scene (where none does, the error target above cannot be
    met by any setting of B-adaptive n=8 there)."""
    name = "B-adaptive n=8, some tolerance: max error <= B n=3's with fewer rays than B n=2"
    rows = res.get("frontier")
    if not rows:
        return [verdict(name, "not run", None)]
    found = []
    for r in rows:
        ok = [
            p
            for p in r["adaptive"]
            if p["max_error"] <= r["B3_max_error"] and p["primary"] < r["B2_primary"]
        ]
        found.append((r["scene"], ok[0]["tolerance"] if ok else None))
    return [
        verdict(
            name,
            ", ".join(
                f"{s} {'tolerance ' + format(t) if t is not None else 'none'}" for s, t in found
            ),
            all(t is not None for _, t in found),
            _failing(s for s, t in found if t is None),
        )
    ]


def _frontier_lines(res) -> list[str]:
    rows = []
    for r in res["frontier"]:
        for p in r["adaptive"]:
            rows.append(
                [
                    r["scene"],
                    p["tolerance"],
                    p["primary"],
                    f"{p['max_error']:.3g}",
                    r["B3_primary"],
                    f"{r['B3_max_error']:.3g}",
                    r["B2_primary"],
                ]
            )
    head = ["scene", "tolerance", "Bad8 primary", "Bad8 max err", "B3 primary", "B3 max err"]
    head += ["B2 primary"]
    lines = ["", "## B-adaptive n=8 as its tolerance goes down (primary rays, max error vs A)", ""]
    return lines + table(head, rows)


def _failing(scenes) -> str:
    scenes = list(scenes)
    return f"not met on {', '.join(scenes)}" if scenes else ""


def speckle_targets(res) -> list[dict]:
    """D (B n=4 over the octree) on the 70k scan against C: primary rays, dark speckle."""
    s = res.get("speckle")
    names = (
        "D n=4 primary rays on the 70k scan at 640x480 <= 1/3 of C's",
        "D n=4 pixels darker than C's by > 16/255 away from silhouettes and shadow edges: none",
    )
    if not s:
        return [verdict(n, "not run", None) for n in names]
    if "error" in s:
        return [verdict(n, f"failed: {s['error']}", False) for n in names]
    ratio = round(s["d_primary"] / max(s["c_primary"], 1), 3)
    return [
        verdict(names[0], f"{s['d_primary']} / {s['c_primary']} = {ratio}", at_most(ratio, 1 / 3)),
        verdict(
            names[1],
            f"{s['darker_steady']} of {s['steady_pixels']} steady pixels ({s['darker_all']} in "
            f"the whole image, {s['image']})",
            s["darker_steady"] == 0,
        ),
    ]


def all_targets(res) -> list[dict]:
    """Every target of the dense-mesh work, in the issue's order, for the sections that ran;
    a quick run's verdicts are marked as not the targets' conditions."""
    sections = set(res.get("sections", ()))
    out = []
    if "dense" in sections:
        out += dense_targets(res)
    if sections & {"workers", "blender", "dask"}:
        out += worker_targets(res)
    if "coherence" in sections:
        out += coherence_targets(res)
    if "frontier" in sections:
        out += frontier_targets(res)
    if "speckle" in sections:
        out += speckle_targets(res)
    if res.get("quick"):
        for v in out:
            v["note"] = "; ".join(x for x in (v["note"], "quick run: small images") if x)
    return out


def earlier_targets(res) -> list[dict]:
    """The octree's first targets (the terrain, the paper's scenes), still measured."""
    out = []
    sections = set(res.get("sections", ()))
    if "scaling" in sections:
        big = [r for r in res["scaling"] if r["with_octree"] and r["polygons"] >= 90000]
        if big:
            r = big[0]
            out.append(
                verdict(
                    f"terrain of 100,000 polygons at {r['image']}, C, < 60 s",
                    f"{r['seconds']} s",
                    below(r["seconds"], 60),
                )
            )
        g = res["scaling_growth"]["octree"]
        out.append(verdict("terrain, C per ray 1k -> 100k, <= 3x", f"{g:.2f}x", at_most(g, 3.0)))
    if "scenes" in sections:
        paper = [r for r in res["scenes"] if r["scene"].startswith("paper_scene_")]
        for alg, limit in (("A", 30), ("C", 10)):
            rs = [r for r in paper if r["algorithm"] == alg]
            if rs:
                worst = max(rs, key=lambda r: r["seconds"])
                out.append(
                    verdict(
                        f"every paper scene with {alg} at 1024x768, < {limit} s",
                        f"slowest {worst['scene']} {worst['seconds']} s at {worst['image']}",
                        below(worst["seconds"], limit),
                    )
                )
    if res.get("quick"):
        for v in out:
            v["note"] = "quick run: small images"
    return out


# ---------------------------------------------------------------- benchmark.md


def table(header: list[str], rows: list[list]) -> list[str]:
    """A Markdown table: a header line, the rule, one line per row (cells as str())."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def _scenes_lines(res) -> list[str]:
    by_scene = {}
    for r in res["scenes"]:
        by_scene.setdefault(r["scene"], {})[r["algorithm"]] = r
    rows = [
        [
            name,
            d["A"]["image"],
            d["A"]["polygons"],
            d["A"]["seconds"],
            d["B"]["seconds"],
            f"{d['C']['seconds']} ({d['C']['search']})",
            d["D"]["seconds"],
            f"{d['A']['rays_per_second']:.0f}",
            f"{d['C']['rays_per_second']:.0f}",
        ]
        for name, d in by_scene.items()
    ]
    head = ["scene", "image", "polygons", "A s", "B(4) s", "C s", "D s", "A rays/s", "C rays/s"]
    return ["", "## Scenes", "", *table(head, rows)]


def _threshold_lines(res) -> list[str]:
    rows = [
        [r["polygons"], r["image"], r["brute_seconds"], r["octree_seconds"]]
        for r in res["threshold"]
    ]
    lines = ["", "## Threshold (C with and without the tree)", ""]
    lines += [f"Current octree.MIN_POLYGONS = {res['min_polygons']}.", ""]
    return lines + table(["polygons", "image", "brute force s", "octree s"], rows)


def _scaling_lines(res) -> list[str]:
    rows = [
        [
            r["polygons"],
            "octree (C)" if r["with_octree"] else "brute force (A)",
            r["image"],
            r["seconds"],
            r["rays"],
            r["us_per_ray"],
        ]
        for r in res["scaling"]
    ]
    lines = ["", "## Time per ray against the polygon count (terrain)", ""]
    lines += table(["polygons", "search", "image", "seconds", "rays", "us per ray"], rows)
    g = res["scaling_growth"]
    return lines + [
        "",
        f"Growth of time per ray from 1,000 to 100,000 polygons: with the octree "
        f"{g['octree']:.2f}x; without it {g['brute_force']:.1f}x (its 100,000 point measured "
        "on a small image).",
    ]


def _inner_loop_lines(res) -> list[str]:
    il = res["inner"]
    rows = []
    for k in ("brute_force", "octree"):
        v = il[k]
        label = "octree (its traversal included)" if k == "octree" else "brute force"
        rows.append(
            [
                label,
                v["pairs"],
                v["seconds"],
                f"{v['pairs_per_second']:.3g}",
                v["multiply_adds_per_test"],
            ]
        )
    roof = il["roofline"]
    rows.append(
        ["roofline: a*b+c", roof["elements"], roof["seconds"], f"{roof['per_second']:.3g}", 1]
    )
    head = ["loop", "pair tests", "seconds", "tests per second", "multiply-adds per test"]
    return ["", "## Inner loop against the numpy roofline", "", *table(head, rows)]


def _sentence(title, d, text) -> list[str]:
    """A section of one sentence, ``text(d)``, or the error the section met."""
    lines = ["", f"## {title}", ""]
    return lines + [f"failed: {d['error']}" if "error" in d else text(d)]


def _memory_lines(res) -> list[str]:
    return _sentence(
        "Memory",
        res["memory"],
        lambda m: (
            f"C, {m['polygons']} polygons at {m['image']}: peak resident "
            f"{m['peak_rss_mb']:.0f} MB ({m['seconds']:.1f} s, {m['rays']} rays)."
        ),
    )


def _dense_lines(res) -> list[str]:
    rows = []
    for r in res["dense"]:
        if "error" in r:
            rows.append([f"failed: {r['error']}", r.get("scene", ""), *[""] * 9])
            continue
        rows.append(
            [
                r["scene"],
                r.get("algorithm", "C"),
                r["polygons"],
                r["image"],
                r["numpy"],
                r["seconds"],
                r["cpu_seconds"],
                r["rays"],
                r["us_per_ray"],
                f"{r['peak_rss_mb']:.0f}",
                r.get("search", ""),
            ]
        )
    head = ["scene", "alg.", "polygons", "image", "numpy", "seconds", "processor s", "rays"]
    head += ["us/ray (processor)", "peak MB", "search"]
    return ["", "## Dense meshes (each render in a fresh process)", "", *table(head, rows)]


def _workers_lines(res) -> list[str]:
    lines = ["", "## Worker processes", ""]
    f12 = res.get("blender") or {}
    rows = (("core", res.get("workers")), ("F12 (bpy)", f12), ("F12 (bpy)", f12.get("subdivided")))
    for label, w in rows:
        if not w:
            continue
        if "error" in w:
            lines.append(f"- {label}: failed: {w['error']}")
            continue
        lines.append(
            f"- {label}, {w['scene']}: 1 worker {w['one_worker_seconds']} s, 2 workers "
            f"{w['two_workers_seconds']} s: {w['speedup']}x{_speedup_extra(w)} (same pixels: "
            f"{w['same_pixels']}; worker processes: {w.get('worker_processes', '-')})."
        )
    cli = (res.get("workers") or {}).get("command_line")
    if cli and "error" not in cli:
        lines.append(
            f"- the command line end to end (`python -m raytree_core render` of the scene's "
            f"JSON, Python's start, the file's reading and the PNG included): 1 worker "
            f"{cli['one_worker_seconds']} s, 2 workers {cli['two_workers_seconds']} s: "
            f"{cli['speedup']}x (same pixels: {cli['same_pixels']})."
        )
    elif cli:
        lines.append(f"- the command line: failed: {cli['error']}")
    d = res.get("dask")
    if d and "error" not in d:
        lines.append(
            f"- Dask LocalCluster (2 workers, 1 thread each), {d['scene']}: {d['dask_seconds']} s "
            f"against 2 local workers {d['local_seconds']} s: {d['ratio']}x (same pixels: "
            f"{d['same_pixels']})."
        )
    elif d:
        lines.append(f"- Dask: failed: {d['error']}")
    return lines


def _coherence_lines(res) -> list[str]:
    rows = []
    for r in res["coherence"]:
        s, e = r["seconds"], r["max_error"]
        rows.append(
            [
                r["scene"],
                r["polygons"],
                r["image"],
                s["A"],
                s["B4"],
                f"{s['A'] / s['B4']:.2f}",
                " ".join(f"{x:.2f}" for x in r.get("paired", {}).get("A/B4", [])) or "-",
                _rays_ratio(r, "B4"),
                _rays_ratio(r, "bound"),
                s["B2"],
                s["B3"],
                s["Bad8"],
                f"{e['B3']:.3g}",
                f"{e['Bad8']:.3g}",
            ]
        )
    head = ["scene", "polygons", "image", "A s", "B4 s", "A/B4 best", "A/B4 each round"]
    head += ["A/B4 rays", "A/bound rays", "B2 s", "B3 s", "Bad8 s", "B3 max err", "Bad8 max err"]
    lines = ["", "## Image coherence: B against A (processor seconds, best of the rounds)", ""]
    lines += [
        "The targets take the median of each round's ratio (A and B n = 4 side by side); the",
        "best times of each, minutes apart, are beside it. A/B4 rays: A's primary rays over",
        "B n = 4's; A/bound: over the fewest any B n = 4 traces that blends no cell across a",
        "change of surface or signature (coherence.must_trace), the most B n = 4 could save.",
        "",
    ]
    return lines + table(head, rows)


def _rays_ratio(row, key) -> str:
    """A's primary rays over B n = 4's (``key`` "B4") or over the bound's ("bound")."""
    primary = row.get("primary", {})
    if "A" not in primary:
        return "-"
    rays = row.get("bound_n4", {}).get("must_trace") if key == "bound" else primary.get(key)
    return f"{primary['A'] / rays:.2f}" if rays else "-"


def _speckle_lines(res) -> list[str]:
    return _sentence(
        "B over the octree on the 70k scan (D n=4 against C)",
        res["speckle"],
        lambda s: (
            f"{s['image']}: primary rays D {s['d_primary']}, C {s['c_primary']}; all rays "
            f"D {s['d_rays']}, C {s['c_rays']}; pixels darker than C by more than 16/255: "
            f"{s['darker_all']} in all, {s['darker_steady']} of the {s['steady_pixels']} pixels "
            "away from silhouettes and shadow edges."
        ),
    )


SECTION_LINES = {
    "scenes": _scenes_lines,
    "threshold": _threshold_lines,
    "scaling": _scaling_lines,
    "inner": _inner_loop_lines,
    "memory": _memory_lines,
    "dense": _dense_lines,
    "coherence": _coherence_lines,
    "frontier": _frontier_lines,
    "speckle": _speckle_lines,
}


def markdown(res) -> str:
    """benchmark.md: the targets first (one line each), then the tables of the sections run."""
    lines = [f"# RayTree benchmark ({'quick' if res['quick'] else 'full'} run)", ""]
    lines.append(f"Machine: {res['machine']}. Load average at start: {res['load_at_start']}.")
    if "malloc" in res:
        lines.append(f"glibc's malloc in this process (its in-process renders): {res['malloc']}.")
    lines.append(f"Sections: {', '.join(res['sections'])}.")
    lines += ["", "## Targets", ""]
    lines += [f"- {verdict_line(v)}" for v in res["targets"]]
    earlier = res.get("earlier_targets")
    if earlier:
        lines += ["", "Earlier targets (the octree on the terrain and the paper's scenes):", ""]
        lines += [f"- {verdict_line(v)}" for v in earlier]
    for name in res["sections"]:
        if name in SECTION_LINES and name in res:
            lines += SECTION_LINES[name](res)
    if set(res["sections"]) & {"workers", "blender", "dask"}:
        lines += _workers_lines(res)
    return "\n".join(lines) + "\n"
