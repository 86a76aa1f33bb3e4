<?xml version="1.0"?>
<!-- A minimal local CF area-type table for tests/test_cf.py (hosejax uses no area types). -->
<area_type_table>
  <version_number>12</version_number>
  <date>2024-01-19</date>
  <entry id="all_area_types"><description>All area types.</description></entry>
</area_type_table>
