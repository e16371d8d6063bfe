<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>Metamold</name>
  <description>Computational design of reusable silicone molds and their 3D-printed metamolds for casting a 3D model (Alderighi et al., Metamolds, SIGGRAPH 2018).</description>
  <version>0.2.0</version>
  <date>2026-12-18</date>
  <maintainer email="metamold-dev@users.noreply.github.com">Metamold Workbench developers</maintainer>
  <license file="LICENSE">LGPL-2.1-or-later</license>
  <url type="repository" branch="main">https://github.com/metamold/MetamoldWorkbench</url>
  <url type="bugtracker">https://github.com/metamold/MetamoldWorkbench/issues</url>
  <url type="readme">https://github.com/metamold/MetamoldWorkbench/blob/main/README.md</url>
  <icon>Resources/icons/Metamold.svg</icon>
  <tag>mold</tag>
  <tag>casting</tag>
  <tag>silicone</tag>
  <tag>mesh</tag>
  <content>
    <workbench>
      <name>Metamold</name>
      <classname>MetamoldWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>Resources/icons/Metamold.svg</icon>
      <freecadmin>0.20.2</freecadmin>
    </workbench>
  </content>
  <!-- FreeCAD's own Python needs only numpy (in every FreeCAD build). The engine's packages
       (requirements/engine.txt) go into the engine's environment, made by Edit > Preferences >
       Metamold, never into FreeCAD's Python: pymeshlab's Qt clashes with FreeCAD's. -->
  <depend type="python">numpy</depend>
</package>
