<?xml version="1.0"?>
<!-- A minimal local CF standard-name table for tests/test_cf.py (cfchecks cannot download the real
     one here). hosejax writes no standard_name attributes, so no entry is needed; one is kept so the
     table has the real table's shape. -->
<standard_name_table>
  <version_number>84</version_number>
  <last_modified>2024-01-19T15:55:10Z</last_modified>
  <institution>hosejax tests</institution>
  <contact>hosejax</contact>
  <entry id="time">
    <canonical_units>s</canonical_units>
    <grib></grib>
    <amip></amip>
    <description>Time.</description>
  </entry>
</standard_name_table>
