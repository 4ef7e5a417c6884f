<!-- Snell's window: a camera under a calm water surface looks up. The whole
     sky above is squeezed into a cone of half-angle arcsin(1/1.333) = 48.6°;
     outside it the surface is a mirror (total internal reflection) showing
     the sandy bottom. gonio render examples/snells_window.xml -o snell.png -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="400"/>
    <default name="height" value="400"/>

    <integrator type="path"><integer name="max_depth" value="8"/></integrator>

    <sensor type="perspective">
        <float name="fov" value="130"/>
        <transform name="to_world"><lookat origin="0, 0, -1" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$width"/><integer name="height" value="$height"/></film>
    </sensor>

    <!-- The water surface at z = 0; its normal points up into the air. -->
    <shape type="rectangle">
        <transform name="to_world"><scale x="60" y="60"/></transform>
        <bsdf type="dielectric">
            <string name="int_ior" value="water"/>
            <string name="ext_ior" value="air"/>
        </bsdf>
    </shape>

    <!-- The sandy bottom, 3 units down, with ripple-free stripes. -->
    <texture type="checkerboard" id="sand">
        <rgb name="color0" value="0.55, 0.45, 0.3"/>
        <rgb name="color1" value="0.35, 0.28, 0.18"/>
        <transform name="to_uv"><scale x="40" y="40"/></transform>
    </texture>
    <shape type="rectangle">
        <transform name="to_world"><scale x="60" y="60"/><translate z="-3"/></transform>
        <bsdf type="diffuse"><ref name="reflectance" id="sand"/></bsdf>
    </shape>

    <!-- Above the water: a tree-like dark column and a red buoy, under a blue sky. -->
    <shape type="cube">
        <transform name="to_world"><scale x="0.3" y="0.3" z="3"/><translate x="2" y="1" z="3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.25, 0.08"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.2" y="-0.8" z="1.2"/>
        <float name="radius" value="0.5"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.1, 0.05"/></bsdf>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.35, 0.55, 0.9"/></emitter>
</scene>
