"""Tables I.1-I.3: tuned gains and crossover per structure beside the report's."""

from scara_drake import studies


def main() -> None:
    print(studies.tables_i().format())


if __name__ == "__main__":
    main()
