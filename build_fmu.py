"""Build the four syncobs FMUs (SyncObserver, ImpactPlant, MeasurementReplay, AdaptiveSyncObserver): with
pythonfmu, or native (C, no Python inside; the binaries were compiled at install time, this only packs).
The same as ``syncobs build-fmu``:

    python build_fmu.py                      # the paper preset, into build/fmus/
    python build_fmu.py --native             # the native kind (linux64, win64, darwin64 and sources)
    python build_fmu.py --out DIR
    python build_fmu.py --model FILE.toml    # sized for the [system] table of FILE.toml
    python build_fmu.py --data meas.csv      # embed a measurement in MeasurementReplay
    python build_fmu.py --tables             # print the interface tables (markdown)
"""

import sys

from syncobs.cli import main

if __name__ == "__main__":
    sys.exit(main(["build-fmu", *sys.argv[1:]]))
