"""Label converters: source datasets' annotation masks onto the 10-class taxonomy.

Each table maps a source label id to a taxonomy class id, or to None (ignored: unlabelled, which
becomes unknown in a grid). Any source id not in the table is ignored too. Following the taxonomy,
open land (grass, sand, bare soil) is "clear road" (6) and each dataset's background is ignored.

- RescueNet (post-Hurricane Michael UAV imagery, 11 labels): the four damage levels map one to one
  (its "minor damage" is the taxonomy's medium damage).
- FloodNet (post-Hurricane Harvey, 10 labels): flooded roads are flood water (0); flooded buildings
  are treated as damaged but standing (2, medium damage); grass is open land (6).
- Semantic Segmentation Satellite Imagery (Houston): a table by label *name* (building, road, water,
  tree, grass, sand, ...); the id order of a given copy of the data is read from a labels JSON,
  since releases differ. `SATELLITE` lists the default order used when none is given.

A labels JSON (`--labels`) overrides or extends any table. Its simplest form is a flat object of
source id -> taxonomy class id (0..9) or null (ignored):
    {"0": null, "7": 6, "11": 6}
The long form has up to three sections:
    {"labels": {"<source id>": <class id or null>, ...},        # by id (same as the flat form)
     "names": {"<source id>": "<source label name>", ...},      # ids named, mapped through NAME_TO_CLASS
     "palette": {"#rrggbb": <source id>, ...}}                  # for colour-coded RGB masks

Background per dataset: RescueNet's and FloodNet's background (id 0; grass, sand, soil, i.e. mostly
open land, but also clutter) is ignored, never taught as a class or as "no terrain": training leaves
ignored pixels out of the loss. To count it as open land instead, pass {"0": 6}.

Dataset version check (`check_dataset_version`): RescueNet's 12-class pre-release used ids 0..11 in
another order (0 background, 1 debris, 2 water, 3-6 building damage levels, 7 vehicle, 8 road,
9 tree, 10 pool, 11 sand). Through the 11-class table it would convert silently and wrongly (debris
as water, water as intact building, ...). A label histogram with id 11 is therefore refused unless
the labels JSON maps id 11 itself (then the user's table is taken as given). Ids above 11 (e.g. 255
padding) are unknown to both versions and ignored as before. A pre-release copy
without any sand pixel cannot be told apart from the histogram; check the dataset's README.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import check_lossless_label_file

RESCUENET: dict[int, int | None] = {
    0: None,  # background
    1: 0,  # water
    2: 1,  # building-no-damage
    3: 2,  # building-minor-damage -> medium damage (still standing)
    4: 3,  # building-major-damage
    5: 4,  # building-total-destruction
    6: 5,  # vehicle
    7: 6,  # road-clear
    8: 7,  # road-blocked
    9: 8,  # tree
    10: 9,  # pool
}

FLOODNET: dict[int, int | None] = {
    0: None,  # background
    1: 2,  # building-flooded -> damaged, standing
    2: 1,  # building-non-flooded
    3: 0,  # road-flooded -> flood water
    4: 6,  # road-non-flooded
    5: 0,  # water
    6: 8,  # tree
    7: 5,  # vehicle
    8: 9,  # pool
    9: 6,  # grass -> open land
}

NAME_TO_CLASS: dict[str, int | None] = {
    "background": None, "unlabeled": None, "unlabelled": None, "clutter": None, "other": None,
    "water": 0, "flood": 0, "flooded": 0, "river": 0,
    "building": 1, "buildings": 1, "house": 1, "roof": 1,
    "car": 5, "cars": 5, "vehicle": 5, "vehicles": 5,
    "road": 6, "roads": 6, "street": 6, "parking": 6, "pavement": 6, "land": 6, "grass": 6, "sand": 6,
    "soil": 6, "bare_soil": 6, "low_vegetation": 6, "field": 6,
    "tree": 8, "trees": 8, "vegetation": 8, "forest": 8,
    "pool": 9, "swimming_pool": 9,
}

SATELLITE_NAMES: dict[int, str] = {0: "background", 1: "building", 2: "road", 3: "water", 4: "tree", 5: "grass", 6: "sand", 7: "car", 8: "pool"}
SATELLITE: dict[int, int | None] = {i: NAME_TO_CLASS[n] for i, n in SATELLITE_NAMES.items()}

TABLES: dict[str, dict[int, int | None]] = {"rescuenet": RESCUENET, "floodnet": FLOODNET, "satellite": SATELLITE}


def lookup_table(table: dict[int, int | None], num_classes: int = 10) -> np.ndarray:
    """A 65536-entry int16 LUT (source id -> class id, -1 ignored), checking the targets."""
    lut = np.full(65536, -1, dtype=np.int16)
    for src, dst in table.items():
        if not 0 <= int(src) < 65536:
            raise SemcovError(f"labels: source id {src} outside 0..65535")
        if dst is not None:
            if not 0 <= int(dst) < num_classes:
                raise SemcovError(f"labels: source id {src} maps to class {dst}; expected 0..{num_classes - 1} or null")
            lut[int(src)] = int(dst)
    return lut


def _palette_ids(rgb: np.ndarray, palette: dict[str, int]) -> np.ndarray:
    """Colour-coded (H, W, 3) RGB mask -> source ids (colours not in the palette -> 65535, ignored)."""
    key = (rgb[..., 0].astype(np.int64) << 16) | (rgb[..., 1].astype(np.int64) << 8) | rgb[..., 2]
    out = np.full(key.shape, 65535, dtype=np.int64)
    for colour, src in palette.items():
        c = colour.lstrip("#")
        if len(c) != 6:
            raise SemcovError(f"labels.palette: expected '#rrggbb' colours, got {colour!r}")
        out[key == int(c, 16)] = int(src)
    return out


LABELS_EXPECTED = ('a JSON object {source id: taxonomy class id 0..9 or null}, e.g. {"0": null, "7": 6}, '
                   "or the long form with 'labels' / 'names' / 'palette' sections")


def _int_key(k) -> bool:
    try:
        int(k)
        return True
    except (TypeError, ValueError):
        return False


def check_labels(doc, where: str = "labels") -> dict:
    """A labels document in its long form (flat {id: class} objects are wrapped as {"labels": ...})."""
    if not isinstance(doc, dict):
        raise SemcovError(f"{where}: expected {LABELS_EXPECTED}; got {type(doc).__name__}")
    if doc and all(_int_key(k) for k in doc):
        doc = {"labels": doc}
    extra = set(doc) - {"labels", "names", "palette"}
    if extra:
        raise SemcovError(f"{where}: key {sorted(extra)[0]!r} is neither a source id nor a section; expected {LABELS_EXPECTED}")
    for section in ("labels", "names", "palette"):
        if section in doc and not isinstance(doc[section], dict):
            raise SemcovError(f"{where}.{section}: expected an object, got {type(doc[section]).__name__}")
    for k, v in doc.get("labels", {}).items():
        if not _int_key(k):
            raise SemcovError(f"{where}.labels: key {k!r} is not a source id (an integer); expected {LABELS_EXPECTED}")
        if v is not None and (isinstance(v, bool) or not isinstance(v, int)):
            raise SemcovError(f"{where}.labels: source id {k} maps to {v!r}; expected a class id 0..9 or null")
    return doc


def load_labels(path: str | Path) -> dict:
    """Read and check a labels JSON (see the module docstring); returns the long form."""
    try:
        doc = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise SemcovError(f"labels: file {path} not found") from None
    except json.JSONDecodeError as e:
        raise SemcovError(f"labels: {path} is not valid JSON ({e.msg} at line {e.lineno})") from None
    return check_labels(doc, f"labels ({path})")


def label_histogram(mask: np.ndarray) -> dict[int, int]:
    """Pixel count per source id of an integer (H, W) mask."""
    values, counts = np.unique(np.asarray(mask).ravel(), return_counts=True)
    return {int(v): int(c) for v, c in zip(values, counts)}


RESCUENET_PRERELEASE_NAMES = {0: "background", 1: "debris", 2: "water", 3: "building-no-damage", 4: "building-minor-damage",
                              5: "building-major-damage", 6: "building-total-destruction", 7: "vehicle", 8: "road",
                              9: "tree", 10: "pool", 11: "sand"}
"""Label order of RescueNet's 12-class pre-release (for the error message; not used to convert)."""


def check_dataset_version(dataset: str, histogram: dict[int, int], labels: dict | None = None, where: str = "mask") -> None:
    """Refuse label histograms that do not fit the dataset's table (module docstring: version check).

    `histogram` is source id -> pixel count over the masks about to be converted.
    """
    user = {int(k) for k in (labels or {}).get("labels", {})}
    if dataset == "rescuenet" and histogram.get(11, 0) > 0 and 11 not in user:
        n11 = histogram[11]
        raise SemcovError(
            f"convert: {where}: RescueNet masks with label id 11 ({n11} pixels; 'sand' in the pre-release) look like the "
            "12-class pre-release (0 background, 1 debris, 2 water, 3-6 building damage, 7 vehicle, 8 road, 9 tree, "
            "10 pool, 11 sand), whose ids differ from the 11-class release this table expects; converting them would be "
            "silently wrong. Use the 11-class RescueNet release, or give --labels with your own {id: class} table "
            'covering every id, e.g. {"0": null, "1": 7, "2": 0, "3": 1, "4": 2, "5": 3, "6": 4, "7": 5, "8": 6, '
            '"9": 8, "10": 9, "11": 6}')


def resolve_table(dataset: str, labels: dict | None = None) -> dict[int, int | None]:
    """The id table of `dataset` with a labels document's overrides applied."""
    if dataset not in TABLES:
        raise SemcovError(f"convert: unknown dataset {dataset!r}; expected one of {sorted(TABLES)}")
    table = dict(TABLES[dataset])
    if labels:
        labels = check_labels(labels)
        if "names" in labels:
            if dataset == "satellite":  # a named id list replaces the default order entirely
                table = {}
            for src, name in labels["names"].items():
                key = str(name).strip().lower().replace(" ", "_").replace("-", "_")
                if key not in NAME_TO_CLASS:
                    raise SemcovError(f"labels.names: label {name!r} has no taxonomy class; give it under 'labels' (id or null)")
                table[int(src)] = NAME_TO_CLASS[key]
        for src, dst in labels.get("labels", {}).items():
            table[int(src)] = None if dst is None else int(dst)
    return table


def convert_mask(mask: np.ndarray, dataset: str, labels: dict | None = None) -> np.ndarray:
    """Map a source label mask onto the taxonomy.

    Args:
        mask: (H, W) integer source ids, or (H, W, 3) RGB colours when `labels` has a palette.
        dataset: 'rescuenet', 'floodnet' or 'satellite'.
        labels: optional labels document (module docstring) with overrides / names / palette.
    Returns:
        (H, W) int16 class ids; -1 for ignored (background, unmapped or unknown source labels).
    """
    mask = np.asarray(mask)
    labels = check_labels(labels) if labels else None
    if mask.ndim == 3 and mask.shape[2] in (3, 4):
        if not labels or "palette" not in labels:
            raise SemcovError(f"convert: {dataset} mask is colour-coded {mask.shape}; give a labels JSON with a 'palette'")
        ids = _palette_ids(mask[..., :3], labels["palette"])
    elif mask.ndim == 2 and np.issubdtype(mask.dtype, np.integer):
        ids = mask.astype(np.int64)
        if dataset == "rescuenet":
            check_dataset_version(dataset, {11: int((ids == 11).sum())}, labels)
    else:
        raise SemcovError(f"convert: expected an (H, W) integer label mask, got shape {mask.shape} dtype {mask.dtype}")
    lut = lookup_table(resolve_table(dataset, labels))
    ids = np.where((ids >= 0) & (ids < 65536), ids, 65535)
    return lut[ids]


def read_raw_mask(path: Path) -> np.ndarray:
    """A label mask file as stored: (H, W) integers, or (H, W, 3) RGB for colour-coded masks; a JPEG
    is refused (`semcov.core.grid.check_lossless_label_file`)."""
    check_lossless_label_file(path, "data")
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise SemcovError(f"data: cannot read label mask {path}")
    if raw.ndim == 3:
        if raw.shape[2] >= 3 and np.array_equal(raw[..., 0], raw[..., 1]) and np.array_equal(raw[..., 1], raw[..., 2]):
            return raw[..., 0]  # a grey mask saved as RGB
        return np.ascontiguousarray(raw[..., 2::-1])
    return raw


def convert_file(dataset: str, src: Path, out: Path, labels: Path | None = None) -> tuple[int, dict[int, int]]:
    """Convert one mask file, or every PNG / TIF / BMP mask in a folder, into PNGs (255 = ignored).

    For a folder `out` is a folder (created). Returns (masks written, output histogram: class id ->
    pixels, -1 for ignored). The source histogram is checked first (`check_dataset_version`), so a
    refused dataset writes nothing.
    """
    from semcov.perception.segmenters import write_label_mask

    doc = load_labels(labels) if labels else None
    if src.is_dir():
        files = sorted(p for p in src.iterdir() if p.suffix.lower() in (".png", ".tif", ".tiff", ".bmp"))
        if not files:
            raise SemcovError(f"convert: no PNG/TIF/BMP masks in {src}")
        targets = [out / (p.stem + ".png") for p in files]
    elif src.is_file():
        files, targets = [src], [out]
    else:
        raise SemcovError(f"convert: {src} not found")
    raws: list[np.ndarray] = []
    source_hist: dict[int, int] = {}
    for f in files:
        raw = read_raw_mask(f)
        if raw.ndim == 2:
            for k, v in label_histogram(raw).items():
                source_hist[k] = source_hist.get(k, 0) + v
        raws.append(raw)
    check_dataset_version(dataset, source_hist, doc, where=str(src))
    targets[0].parent.mkdir(parents=True, exist_ok=True)
    out_hist: dict[int, int] = {}
    for f, t, raw in zip(files, targets, raws):
        mask = convert_mask(raw, dataset, doc)
        for k, v in label_histogram(mask).items():
            out_hist[k] = out_hist.get(k, 0) + v
        write_label_mask(t, mask)
    return len(files), out_hist


def format_histogram(hist: dict[int, int]) -> str:
    """Lines 'class id name pixels share' of a converted histogram (-1 = ignored)."""
    from semcov.core.taxonomy import DEFAULT_CLASSES

    names = {c.id: c.name for c in DEFAULT_CLASSES}
    total = max(sum(hist.values()), 1)
    return "\n".join(f"  {k:>3} {names.get(k, 'ignored (unlabelled)'):<28}{v:>12} px {v / total:7.1%}" for k, v in sorted(hist.items()))
