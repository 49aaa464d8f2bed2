<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access-control policy of the elhs suite (namespace /elhs).
     Use: ros2 security create_permission KEYSTORE /elhs/<enclave> config/security/elhs_policy.xml
     Not testable with the PyPI Fast DDS (built without security); see docs/safety.md. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/elhs/plant_sim">
      <profiles>
        <profile ns="/elhs" node="plant_sim">
          <topics publish="ALLOW">
            <topic>state</topic>
            <topic>truth</topic>
            <topic>/clock</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>command</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/start</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/elhs/daq_bridge">
      <profiles>
        <profile ns="/elhs" node="daq_bridge">
          <topics publish="ALLOW">
            <topic>state</topic>
            <topic>bridge_status</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>command</topic>
            <topic>estop</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/arm</service>
            <service>~/disarm</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/elhs/edo">
      <profiles>
        <profile ns="/elhs" node="edo">
          <topics publish="ALLOW">
            <topic>estimate</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>state</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/elhs/controller">
      <profiles>
        <profile ns="/elhs" node="controller">
          <topics publish="ALLOW">
            <topic>command</topic>
            <topic>status</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>state</topic>
            <topic>estimate</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/elhs/recorder">
      <profiles>
        <profile ns="/elhs" node="recorder">
          <topics publish="ALLOW">
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>state</topic>
            <topic>truth</topic>
            <topic>command</topic>
            <topic>estimate</topic>
            <topic>status</topic>
            <topic>bridge_status</topic>
            <topic>/diagnostics</topic>
            <topic>/clock</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/elhs/run_orchestrator">
      <profiles>
        <profile ns="/elhs" node="run_orchestrator">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <services request="ALLOW">
            <service>plant_sim/start</service>
            <service>daq_bridge/arm</service>
            <service>daq_bridge/disarm</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/elhs/edo_controller">
      <profiles>
        <profile ns="/elhs" node="edo">
          <topics publish="ALLOW">
            <topic>estimate</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>state</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
        <profile ns="/elhs" node="controller">
          <topics publish="ALLOW">
            <topic>command</topic>
            <topic>status</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>state</topic>
            <topic>estimate</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
