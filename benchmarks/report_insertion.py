"""The insertion records of ``data/runs/<shape>/insertion`` against chapter 8's admittances
on chapter 8's own starts, as chapter 9 reports them (docs/theory.md §17.9): the time
criterion per task and frame in both engines, with why the insertion A is slower where it
is, and the price in the thesis's own terms.  Everything is read from the committed
records and the ``insertion`` rollouts of ``data/rollouts`` (``make insertion-runs``,
``make rollouts``): :mod:`admlib.figures.insertion_design` computes the tables.

    PYTHONPATH=$PWD python benchmarks/report_insertion.py [--part time|price|all]

Prints figures only; nothing is asserted.
"""
from __future__ import annotations

import argparse


def main():
    from admlib.figures import insertion_design as D
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("time", "price", "all"), default="all")
    a = ap.parse_args()
    d = D.load()
    if a.part in ("time", "all"):
        for e in d.mc.engines:
            print(f"## {e}\n\n" + D.time_markdown(d, e))
    if a.part in ("price", "all"):
        print(D.price_markdown(D.thesis_price(d)))


if __name__ == "__main__":
    main()
