<?xml version='1.0' encoding='UTF-8'?>
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab containers="1" tab_name="tentacle">
   <Container>
    <DockSplitter orientation="-" sizes="0.1429;0.1429;0.1429;0.1429;0.1429;0.1429;0.1429" count="7">
     <DockArea name="x1">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/tentacle/x1/status/measured" color="#1f77b4"/>
       <curve name="/tentacle/x1/status/reference" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="y1">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/tentacle/y1/status/measured" color="#1f77b4"/>
       <curve name="/tentacle/y1/status/reference" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="x2">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/tentacle/x2/status/measured" color="#1f77b4"/>
       <curve name="/tentacle/x2/status/reference" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="y2">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/tentacle/y2/status/measured" color="#1f77b4"/>
       <curve name="/tentacle/y2/status/reference" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="x3">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/tentacle/x3/status/measured" color="#1f77b4"/>
       <curve name="/tentacle/x3/status/reference" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="y3">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/tentacle/y3/status/measured" color="#1f77b4"/>
       <curve name="/tentacle/y3/status/reference" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="errors">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/tentacle/x1/status/error" color="#1f77b4"/>
       <curve name="/tentacle/y1/status/error" color="#d62728"/>
       <curve name="/tentacle/x2/status/error" color="#2ca02c"/>
       <curve name="/tentacle/y2/status/error" color="#ff7f0e"/>
       <curve name="/tentacle/x3/status/error" color="#9467bd"/>
       <curve name="/tentacle/y3/status/error" color="#8c564b"/>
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
 <previouslyLoaded_Datafiles/>
</root>
