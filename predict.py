"""Score meshes / point clouds with a trained checkpoint. See README.md; logic in distinct.predict."""

from distinct.predict import main

if __name__ == "__main__":
    main()
