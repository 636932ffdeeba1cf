#!/usr/bin/env bash
# Refit the three model files from the campaign's records, then regenerate the reproduction report and the
# tables of docs/refit.md from them (the order matters: the report and the page read the files).
#   bash bench/refit_all.sh        (about 10 minutes on one core)
set -euo pipefail
cd "$(dirname "$0")/.."
pts=bench/results/reproduction/points
hooke=(--where contact=hooke --where e=0.7 --where n=2000)
jamrheo fit "$pts" "${hooke[@]}" --out bench/results/model_fit.json
jamrheo fit "$pts" "${hooke[@]}" --form collapse --out bench/results/model_fit_collapse.json
jamrheo fit "$pts" --where contact=hertz --out bench/results/model_fit_hertz.json
python -m jamrheo.reproduce --report --root bench/results/reproduction
python bench/refit_docs.py
