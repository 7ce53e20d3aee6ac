<?xml version='1.0' encoding='UTF-8'?>
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab containers="1" tab_name="bench">
   <Container>
    <DockSplitter orientation="-" sizes="0.25;0.25;0.25;0.25" count="4">
     <DockArea name="strain">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/bench/strain/strain" color="#1f77b4"/>
       <curve name="/bench/controller_status/reference" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="temperature">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/bench/temperature/temperature" color="#1f77b4"/>
       <curve name="/bench/temperature_estimate/temperature" color="#d62728"/>
       <curve name="/bench/controller_status/setpoint_c" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="duty">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/duty_cycle/applied/duty[0]" color="#1f77b4"/>
       <curve name="/bench/controller_status/duty_requested" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="error">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="tracking error" color="#9467bd"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad MCAP"/>
 </Plugins>
 <customMathEquations>
  <snippet name="tracking error">
   <global></global>
   <function>return value - v1</function>
   <linked_source>/bench/controller_status/strain</linked_source>
   <additional_sources>
    <v1>/bench/controller_status/reference</v1>
   </additional_sources>
  </snippet>
 </customMathEquations>
 <previouslyLoaded_Datafiles/>
</root>
