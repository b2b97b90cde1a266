"""`make demo`: what the pipeline can do so far on the bundled sample images."""

from pipeline import models_table


def main():
    return models_table.main()


if __name__ == "__main__":
    raise SystemExit(main())
