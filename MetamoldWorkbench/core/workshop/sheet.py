"""The casting sheet: one HTML page per mold for the workshop bench (issue 8).

Made from result.json alone (so the GUI can make it from a document's ``Result`` too): the
pictures of OUTDIR, the print list, silicone per piece (parts A and B) and resin in grams,
and the steps of the paper's fabrication process (§5.3, Fig. 2): each silicone piece is
poured onto its metamold inside its walls (the metamold's face is the model's shape, so no
model is needed), the pieces are then closed together and the resin goes in through the
spout with the vents up.
"""
import html
import os

PICTURES = (("preview.png", "Segmentation and extraction directions (Fig. 14)"),
            ("exploded.png", "Metamolds, silicone pieces and model, exploded (Fig. 2)"))


def _fmt(x, unit=""):
    if x is None:
        return "-"
    return f"{x:,.1f}{unit}" if isinstance(x, float) else f"{x}{unit}"


def pour_order(result):
    """The workshop steps, in the order a person works, as plain sentences; each says only
    what this mold has (its keys, dams, vents, pipes and expected bubbles)."""
    pieces = result["pieces"]
    mats = result.get("materials") or {}
    sil = {p["index"]: p for p in mats.get("silicone_g", [])}
    steps = ["Print every part of the print list (metamolds, walls and any pipes); each "
             "metamold has its piece number engraved on its flat underside (metamold_0 a "
             "0) and beside it which way is up when the resin is poured (an arrow; a ring "
             "round a dot where the underside faces up, round a cross where it faces "
             "down), and each wall the number of the metamold it stands round."]
    pipes = result.get("pipes") or []
    below = mats.get("silicone_below_wall_top_mm")
    below = "just" if below is None else _fmt(float(below), " mm")
    for p in pieces:
        i = p["index"]
        grams = sil.get(i)
        amount = (f"{grams['A_g']:.1f} g of part A + {grams['B_g']:.1f} g of part B"
                  if grams else f"{p['silicone_volume_mm3'] / 1000.0:.1f} cm3 of silicone")
        up = p.get("silicone_pour_direction")
        level = f" ({_vec(up)} up in the model's frame)" if up else ""
        own = [q["file"] for q in pipes if q["piece"] == i]
        slide = (f" slide {', '.join(own)} in along {'its' if len(own) == 1 else 'their'} "
                 f"own axis onto {'its peg' if len(own) == 1 else 'their pegs'} (through "
                 "the wall where one passes it; a little clay seals the gap);" if own else "")
        out = (f" pull {', '.join(own)} out of the silicone along "
               f"{'its' if len(own) == 1 else 'their'} own axis;" if own else "")
        steps.append(f"Piece {i}: stand metamold_{i} on its engraved underside on a level "
                     f"bench{level} and walls {4 * i} to {4 * i + 3} around it;{slide} mix "
                     f"{amount}, degas, pour it onto the metamold until it stands {below} "
                     "below the walls' top edge, level with the box face (the piece's flat "
                     f"back), and let it cure;{out} then take the walls off and lift the "
                     "silicone piece straight up off the metamold.")
    keys, dams = int(result.get("registration_keys", 0)), int(result.get("dams", 0))
    if keys or dams:
        locate = " and ".join(x for x in (_count(keys, "registration key"),
                                          _count(dams, "sealing dam")) if x)
        close = f"{locate} locate the pieces and seal the seams"
    else:
        close = "this mold has no registration keys or sealing dams: line the pieces up by " \
                "their parting surfaces and seal the seams from outside"
    stances = resin_stances(result)
    steps.append(f"Close the silicone pieces ({close}) and strap them together with "
                 f"{_vec(result.get('resin_pour_direction'))} up"
                 f"{': ' + '; '.join(stances) if stances else ''}.{seam_notes(result)}")
    spout = result.get("spout") or {}
    resin = mats.get("resin_g")
    rvol = mats.get("resin_volume_cm3")
    amount = (f"{resin['total_g']:.1f} g of resin" if resin else
              f"{rvol:.1f} cm3 of resin" if rvol is not None else "the resin")
    n_vents = len(result.get("vents", []))
    air = ("the vent lets the air out" if n_vents == 1 else
           f"the {n_vents} vents let the air out" if n_vents else "the spout lets the air out")
    steps.append(f"Pour {amount} through the spout ({_fmt(spout.get('diameter_mm'), ' mm')})"
                 f"; {air}.")
    for pk in result.get("unvented_pockets", []):
        tilt = (f"tilt the mold {pk['tilt_deg']:g} degrees, so that {_vec(pk['tilt_up'])} "
                "points up, while the resin is liquid to let it out, then back"
                if pk.get("tilt_up") else
                "tilting the mold does not let it out: fill the hollow afterwards")
        steps.append(f"Expect a bubble at {_vec(pk['position'])} ({pk['depth_mm']:.1f} mm "
                     f"deep, {pk['reason']}): {tilt}.")
    steps.append("After the resin has cured, open the pieces along their extraction "
                 "directions and take the cast out.")
    return steps


#: as core.mold.metamold.FACING_DEG: within this angle of the resin's up a face is "up"
FACING_DEG = 30.0


def resin_stances(result):
    """How each silicone piece is held while the resin is poured, in the words of its
    metamold's pour mark: its flat back (the face that was level while its silicone cured,
    opposite its metamold's underside) up or down, or on its side as the arrow on its
    metamold's underside shows."""
    import math
    r = result.get("resin_pour_direction")
    out = []
    for p in result["pieces"]:
        s = p.get("silicone_pour_direction")
        i = p["index"]
        if not (r and s):
            continue
        c = sum(a * b for a, b in zip(r, s)) / math.sqrt(sum(a * a for a in s) *
                                                            sum(b * b for b in r))
        if c >= math.cos(math.radians(FACING_DEG)):
            out.append(f"piece {i} with its flat back up")
        elif c <= -math.cos(math.radians(FACING_DEG)):
            out.append(f"piece {i} with its flat back down")
        else:
            out.append(f"piece {i} on its side, the way the arrow under metamold_{i} "
                       "points (mark it on the silicone before you lift it off)")
    return out


def seam_notes(result):
    """' ' + what the closing step must make up for on the seams without a dam or with
    fewer than two keys (result.json's ``seams``; the reasons are in skipped_features),
    or ''."""
    if not (result.get("dams") or result.get("registration_keys")):
        return ""           # the closing step says so for the whole mold
    notes = []
    for seam in result.get("seams", []):
        a, b = seam["pieces"]
        if not seam.get("dams"):
            notes.append(f"the seam between pieces {a} and {b} has no sealing dam: press "
                         "a roll of clay along it on the outside of the closed mold")
        if seam.get("keys", 0) < 2:
            notes.append(f"pieces {a} and {b} have {_count(seam.get('keys', 0), 'key') or 'no key'}"
                         " between them: line them up by their parting surfaces")
    text = "; ".join(notes)
    return f" {text[:1].upper()}{text[1:]}." if notes else ""


def _count(n, what):
    return f"{n} {what}{'' if n == 1 else 's'}" if n else ""


def _size(sizes, k):
    """'a x b x c' mm of part k, '-' where result.json does not give it."""
    return " x ".join(f"{x:.0f}" for x in sizes[k]) if k < len(sizes) else "-"


def _vec(v):
    return "(" + ", ".join(f"{x:.2f}" for x in v) + ")" if v else "-"


def casting_sheet_html(result, folder=None, title=None):
    """The page as a string; pictures are linked when they exist in ``folder``."""
    e = html.escape
    name = title or os.path.basename(result.get("input", {}).get("path", "model"))
    mats = result.get("materials") or {}
    sil = {p["index"]: p for p in mats.get("silicone_g", [])}
    L = ["<!DOCTYPE html>", "<html><head><meta charset='utf-8'>",
         f"<title>Casting sheet: {e(name)}</title>",
         "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto}"
         "table{border-collapse:collapse}td,th{border:1px solid #999;padding:.2em .6em;"
         "text-align:right}th{background:#eee}img{max-width:100%}</style></head><body>",
         f"<h1>Casting sheet: {e(name)}</h1>",
         f"<p>{len(result['pieces'])} silicone pieces, genus {result['input']['genus']}, "
         f"{result.get('membranes', 0)} membranes; cavity scale for resin shrinkage "
         f"{result.get('shrinkage', 1.0):.4f}.</p>"]
    for fname, caption in PICTURES:
        if folder is None or os.path.isfile(os.path.join(folder, fname)):
            L.append(f"<figure><img src='{e(fname)}' alt='{e(caption)}'>"
                     f"<figcaption>{e(caption)}</figcaption></figure>")
    s = mats.get("silicone") or {}
    L += ["<h2>Silicone</h2>",
          f"<p>{e(s.get('name', 'silicone'))}: {e(s.get('description', ''))}, density "
          f"{_fmt(s.get('density'))} g/cm3, mix {e(':'.join(str(x) for x in s.get('mix_ratio_by_weight', [])))}"
          f" by weight, pot life {_fmt(s.get('pot_life_min'), ' min')}.</p>",
          "<table><tr><th>piece</th><th>direction</th><th>volume (cm3)</th><th>A (g)</th>"
          "<th>B (g)</th><th>total (g)</th></tr>"]
    for p in result["pieces"]:
        g = sil.get(p["index"], {})
        L.append(f"<tr><td>{p['index']}</td><td>{_vec(p['direction'])}</td>"
                 f"<td>{_fmt((p['silicone_volume_mm3'] or 0) / 1000.0)}</td>"
                 f"<td>{_fmt(g.get('A_g'))}</td><td>{_fmt(g.get('B_g'))}</td>"
                 f"<td>{_fmt(g.get('total_g'))}</td></tr>")
    L.append("</table>")
    r = mats.get("resin") or {}
    rg = mats.get("resin_g") or {}
    L += ["<h2>Resin</h2>",
          f"<p>{e(r.get('name', 'resin (no preset chosen)'))}: volume "
          f"{_fmt(mats.get('resin_volume_cm3'), ' cm3')}, {_fmt(rg.get('total_g'), ' g')} "
          f"(A {_fmt(rg.get('A_g'), ' g')}, B {_fmt(rg.get('B_g'), ' g')}).</p>",
          "<h2>Print list</h2>", "<table><tr><th>file</th><th>size (mm)</th>"
          "<th>print (h)</th><th>plastic (g)</th></tr>"]
    plan = result.get("print")
    rows = []           # (file, size, {"hours", "plastic_g"} or None)
    if plan:
        for part in plan["parts"]:
            rows += [(f"print/{f['file']}", " x ".join(f"{x:.0f}" for x in f["size_mm"]),
                      f.get("print")) for f in part["files"]]
        if plan.get("dowels"):
            rows.append((f"print/dowel.stl x {plan['dowels']}", "-", None))
    else:
        sizes, est = mats.get("metamold_size_mm") or [], mats.get("metamold_print") or []
        n = max(len(sizes), len(mats.get("metamold_plastic_g", [])))
        rows += [(f"metamold_{i}.stl", _size(sizes, i), est[i] if i < len(est) else None)
                 for i in range(n)]
        walls, west = mats.get("wall_size_mm") or [], mats.get("wall_print") or []
        rows += [(f"wall_{j}.stl", _size(walls, j), west[j] if j < len(west) else None)
                 for j in range(len(walls))]
        pipes, pest = mats.get("pipe_size_mm") or [], mats.get("pipe_print") or []
        rows += [(p["file"], _size(pipes, k), pest[k] if k < len(pest) else None)
                 for k, p in enumerate(result.get("pipes") or [])]
    timed = [r[2] for r in rows if r[2]]
    for name, size, t in rows:
        L.append(f"<tr><td>{e(name)}</td><td>{size}</td><td>{_fmt(t and t['hours'])}</td>"
                 f"<td>{_fmt(t and t['plastic_g'])}</td></tr>")
    if timed:
        L.append(f"<tr><td>all parts</td><td>-</td>"
                 f"<td>{_fmt(round(sum(t['hours'] for t in timed), 1))}</td>"
                 f"<td>{_fmt(round(sum(t['plastic_g'] for t in timed)))}</td></tr>")
    L.append("</table>")
    if timed:
        prof = mats.get("print_profile") or {}
        solid = sum(mats.get("metamold_plastic_g", [])) + (mats.get("wall_plastic_g") or 0)
        L.append(f"<p>Times and grams are estimates for {prof.get('layer_mm', 0.2):g} mm "
                 f"layers, {prof.get('perimeters', 3)} perimeters and "
                 f"{100 * prof.get('infill', 0.2):.0f}% infill (Resources/materials.json); "
                 "your slicer's figures are the ones to trust. Printed solid, the parts "
                 f"take {solid:.0f} g.</p>")
    L += ["<h2>Pour order</h2>", "<ol>"]
    L += [f"<li>{e(step)}</li>" for step in pour_order(result)]
    L += ["</ol>", "</body></html>", ""]
    return "\n".join(L)


def write_casting_sheet(folder, result):
    path = os.path.join(folder, "casting_sheet.html")
    with open(path + ".part", "w") as fh:
        fh.write(casting_sheet_html(result, folder))
    os.replace(path + ".part", path)
    return path
