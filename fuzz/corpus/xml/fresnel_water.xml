<!-- Fresnel on water: seen from above (θ ≈ 0°) water reflects 2 % of the sky
     and you look into it; toward the horizon (grazing) the reflectance climbs
     to 100 % and the lake becomes a mirror of the sky.
     Two views of the same lake:
       gonio render examples/fresnel_water.xml -o above.png
       gonio render examples/fresnel_water.xml -o grazing.png -D origin="0, -12, 0.4" -D target="0, 10, 0" -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="400"/>
    <default name="height" value="300"/>
    <default name="origin" value="0, -1, 8"/>
    <default name="target" value="0, 0, 0"/>

    <integrator type="path"><integer name="max_depth" value="6"/></integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="$origin" target="$target" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$width"/><integer name="height" value="$height"/></film>
    </sensor>

    <shape type="rectangle">
        <transform name="to_world"><scale x="100" y="100"/></transform>
        <bsdf type="dielectric"><string name="int_ior" value="water"/></bsdf>
    </shape>
    <!-- The lake bed: dark stones, 0.5 below the surface. -->
    <texture type="checkerboard" id="stones">
        <rgb name="color0" value="0.12, 0.1, 0.06"/>
        <rgb name="color1" value="0.3, 0.25, 0.15"/>
        <transform name="to_uv"><scale x="200" y="200"/></transform>
    </texture>
    <shape type="rectangle">
        <transform name="to_world"><scale x="100" y="100"/><translate z="-0.5"/></transform>
        <bsdf type="diffuse"><ref name="reflectance" id="stones"/></bsdf>
    </shape>
    <!-- An overcast sky, and a far ridge of hills to see mirrored at grazing angles. -->
    <shape type="cube">
        <transform name="to_world"><scale x="60" y="2" z="3"/><translate y="60"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.15, 0.3, 0.12"/></bsdf>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.8, 0.85, 0.95"/></emitter>
</scene>
