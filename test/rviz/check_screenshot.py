#!/usr/bin/python3
"""Checks that an rviz screenshot shows the topo_em displays.

Only rviz's 3D view is looked at: the block of columns and rows dominated by the background
colour, so the panels (the legend's colour swatches among them) cannot pass the check. Inside it:
  - each --expect colour covers at least --min-pixels pixels (the trajectory's points are unlit,
    so they keep the palette's exact colour);
  - at least --min-colors colours of the default palette do (for bags whose states are unknown);
  - at least --min-label-pixels pixels are white (the map display's node labels);
  - with --min-palette-fraction F: of the pixels in a palette colour or in the removed states'
    grey (#BBBBBB), at least the fraction F are palette colours (the trajectory reads in live
    states, not in removed ones).

Usage: check_screenshot.py SHOT.png [--expect HEX,HEX,...] [--min-pixels N] [--tolerance T]
                           [--min-colors K] [--min-label-pixels L] [--background HEX]
                           [--min-palette-fraction F]
Prints what it counted; exit status 0 when every condition holds, 1 otherwise.
"""
import argparse
import sys

import numpy as np
from PIL import Image

# The default palette, "Okabe-Ito + Tol muted (16)", as in src/rviz/palette.cpp; test_palette
# pins the same values there.
DEFAULT_PALETTE = ["E69F00", "56B4E9", "009E73", "F0E442", "0072B2", "D55E00", "CC79A7",
                   "CC6677", "332288", "DDCC77", "117733", "88CCEE", "882255", "44AA99",
                   "999933", "AA4499"]


REMOVED_GREY = "BBBBBB"  # Palette::removedColor(), Tol's grey


def parse_hex(h):
    h = h.strip().lstrip("#")
    return np.array([int(h[k:k + 2], 16) for k in (0, 2, 4)], dtype=np.int16)


def near(pixels, rgb, tolerance):
    return np.all(np.abs(pixels - rgb) <= tolerance, axis=-1)


def solid(mask):
    """mask where the pixel and its 4 neighbours are all set."""
    out = mask.copy()
    out[1:, :] &= mask[:-1, :]
    out[:-1, :] &= mask[1:, :]
    out[:, 1:] &= mask[:, :-1]
    out[:, :-1] &= mask[:, 1:]
    out[0, :] = out[-1, :] = False
    out[:, 0] = out[:, -1] = False
    return out


def view_box(pixels, background):
    """(top, bottom, left, right) of the 3D view, or None when no background is seen."""
    mask = near(pixels, background, 2)
    cols, rows = mask.sum(axis=0), mask.sum(axis=1)
    if cols.max() == 0:
        return None
    # The view's columns hold hundreds of background pixels; a panel's swatch, a dozen.
    xs = np.nonzero(cols >= 0.2 * cols.max())[0]
    ys = np.nonzero(rows >= 0.2 * rows.max())[0]
    return ys[0], ys[-1] + 1, xs[0], xs[-1] + 1


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("shot")
    parser.add_argument("--expect", default="")
    parser.add_argument("--min-pixels", type=int, default=50)
    parser.add_argument("--tolerance", type=int, default=3)
    parser.add_argument("--min-colors", type=int, default=2)
    parser.add_argument("--min-label-pixels", type=int, default=50)
    parser.add_argument("--background", default="303030")
    parser.add_argument("--min-palette-fraction", type=float, default=None)
    args = parser.parse_args()
    pixels = np.asarray(Image.open(args.shot).convert("RGB"), dtype=np.int16)
    box = view_box(pixels, parse_hex(args.background))
    if box is None:
        print("no 3D view found (no pixel of the background colour #%s)" % args.background)
        return 1
    top, bottom, left, right = box
    view = pixels[top:bottom, left:right]
    print("3D view: x %d..%d, y %d..%d" % (left, right, top, bottom))
    ok = True
    for h in [h for h in args.expect.split(",") if h.strip()]:
        n = int(near(view, parse_hex(h), args.tolerance).sum())
        good = n >= args.min_pixels
        ok = ok and good
        print("expected #%s: %d pixels %s" % (h.strip().upper(), n, "ok" if good else "TOO FEW"))
    present = sum(1 for h in DEFAULT_PALETTE
                  if near(view, parse_hex(h), args.tolerance).sum() >= args.min_pixels)
    good = present >= args.min_colors
    ok = ok and good
    print("palette colours with >= %d pixels: %d (need %d) %s" %
          (args.min_pixels, present, args.min_colors, "ok" if good else "TOO FEW"))
    if args.min_palette_fraction is not None:
        # Solid pixels only (the pixel and its 4 neighbours in the colour): a trajectory point
        # is drawn several pixels wide, while the labels' anti-aliased edges pass through every
        # grey, the removed states' one among them.
        in_palette = np.zeros(view.shape[:2], dtype=bool)
        for h in DEFAULT_PALETTE:
            in_palette |= solid(near(view, parse_hex(h), args.tolerance))
        palette_px = int(in_palette.sum())
        grey_px = int(solid(near(view, parse_hex(REMOVED_GREY), args.tolerance)).sum())
        fraction = palette_px / max(1, palette_px + grey_px)
        good = palette_px > 0 and fraction >= args.min_palette_fraction
        ok = ok and good
        print("trajectory pixels: %d in palette colours, %d removed grey: %.4f palette (need %.2f) %s" %
              (palette_px, grey_px, fraction, args.min_palette_fraction, "ok" if good else "TOO FEW"))
        for h in DEFAULT_PALETTE:
            n = int(near(view, parse_hex(h), args.tolerance).sum())
            if n:
                print("  #%s: %d pixels" % (h, n))
    white = int(near(view, parse_hex("FFFFFF"), 8).sum())
    good = white >= args.min_label_pixels
    ok = ok and good
    print("label (white) pixels: %d (need %d) %s" % (white, args.min_label_pixels, "ok" if good else "TOO FEW"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
