"""Evaluate detectors and baselines. See README.md; all logic lives in distinct.evaluation."""

from distinct.evaluation.app import main

if __name__ == "__main__":
    main()
