<?xml version="1.0"?>
<!-- A minimal local CF standardized region list for tests/test_cf.py (hosejax uses no regions). -->
<standardized_region_list>
  <version_number>4</version_number>
  <date>2024-01-19</date>
  <entry id="global"></entry>
</standardized_region_list>
