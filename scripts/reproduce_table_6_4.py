"""Print our Table 6.4 beside the report's (see scara_drake.studies.table_6_4)."""

from scara_drake import studies


def main() -> None:
    print(studies.table_6_4().format())


if __name__ == "__main__":
    main()
