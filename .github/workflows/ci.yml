# hacaudit's own CI: everything is in .ci/run (the README's setup and test command, ruff,
# then a short training run gated with hacaudit check), so that it runs the same anywhere.
name: ci

on:
  push:
  pull_request:
  workflow_dispatch:

jobs:
  run:
    runs-on: ubuntu-latest
    # Debian, as the README assumes: its chromium and mesa-vulkan-drivers packages are the
    # ones scripts/install_test_deps.sh installs (the job runs as root, so apt-get works).
    container: python:3.11-bookworm
    timeout-minutes: 90
    env:
      CI: "true"  # a test whose system package is missing fails instead of skipping
      RERUN_ANALYTICS: "0"
    steps:
      - uses: actions/checkout@v4
      - name: .ci/run
        run: bash .ci/run
      - name: The gate's report, as a page
        if: always()
        run: |
          if [ -f runs/ci/eval.mcap ]; then
            . .venv/bin/activate
            hacaudit report runs/ci/eval.mcap --format markdown >> "$GITHUB_STEP_SUMMARY"
            hacaudit report runs/ci/eval.mcap --format html --out runs/ci/report.html
          fi
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: ci-run
          path: |
            runs/ci/report.html
            runs/ci/eval.mcap
          if-no-files-found: ignore
