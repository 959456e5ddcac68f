"""Train the distinctiveness network. See README.md; all logic lives in distinct.train."""

from distinct.train import main

if __name__ == "__main__":
    main()
