<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS endpoint profiles for the data-sharing experiment of `make bench`
  (elhs_bringup.bench, ping-pong variant processes_bounded_datasharing). rmw_fastrtps
  turns data sharing off on every endpoint unless RMW_FASTRTPS_USE_QOS_FROM_XML=1; with
  it, these defaults apply: data sharing where the type allows it (bounded, plain), and
  the history memory policy rmw_fastrtps uses itself. Only endpoint QoS is set here:
  discovery and transports stay as the environment sets them (LOCALHOST).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="elhs_datasharing_writer" is_default_profile="true">
      <qos>
        <data_sharing><kind>AUTOMATIC</kind></data_sharing>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="elhs_datasharing_reader" is_default_profile="true">
      <qos>
        <data_sharing><kind>AUTOMATIC</kind></data_sharing>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>
  </profiles>
</dds>
